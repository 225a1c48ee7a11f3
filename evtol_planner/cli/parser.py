"""The ``evtol-planner`` command line: its subcommands and their flags, each with its help."""
from __future__ import annotations

import argparse

from . import commands as C

DESCRIPTION = ("evtol-planner: minimum-energy hover-to-cruise transitions, planned, re-simulated, flown over "
               "ROS 2 and recorded (docs/reference.md)")


def build_parser():
    from evtol_planner.studies.paper import POINT_TIME_LIMIT_S

    ap = argparse.ArgumentParser(prog="evtol-planner", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="solve the minimum-energy transition")
    p.add_argument("--config", help="aircraft YAML (default: the shipped lift_plus_cruise.yaml)")
    p.add_argument("--control-points", type=int, metavar="N",
                   help="spline control points per rotor group, in [4, 24] (default: the config's)")
    p.add_argument("--final-speed-m-s", type=float, metavar="V",
                   help="horizontal speed at the end, in [1, 200] m/s (default: the config's mission)")
    p.add_argument("--transcription", choices=["collocation", "trapezoidal", "paper"], default="collocation",
                   help="collocation: Hermite–Simpson; paper: the paper's explicit march (default collocation)")
    p.add_argument("--intervals", type=int,
                   help="transcription intervals, in [10, 400] (default 60 collocation and trapezoidal / 30 paper)")
    p.add_argument("--json", metavar="OUT", help="write the plan file (docs/plan_schema.md)")
    p.add_argument("--csv", metavar="OUT", help="write the plan's points as columns")
    p.add_argument("--plot", metavar="OUT.png", help="write the paper's Fig 3/4 for the plan")
    p.add_argument("--quiet", action="store_true", help="no summary table on stdout")
    p.set_defaults(func=C.cmd_plan)

    s = sub.add_parser("simulate", help="re-simulate a plan (JSON) or a control history (CSV) with solve_ivp")
    s.add_argument("input", help="a plan file (evtol-planner plan --json) or a control-history CSV")
    s.add_argument("--json", metavar="OUT", help="write the re-simulation and its comparison with the plan")
    s.add_argument("--config", help="aircraft YAML to fly it on (default: the shipped lift_plus_cruise.yaml)")
    s.add_argument("--rtol", type=float, default=1e-8,
                   help="DOP853's relative and absolute tolerance, in [1e-12, 1e-3] (default 1e-8)")
    s.add_argument("--no-pitch-hold", action="store_true",
                   help="a plan for an aircraft with a tail: fly its elevator without the pitch hold (diverges when "
                        "the airframe is unstable in pitch)")
    s.set_defaults(func=C.cmd_simulate)

    r = sub.add_parser("rotor", help="BEM analysis of one rotor over an rpm × axial-speed × edgewise-speed grid")
    r.add_argument("geometry", help="rotor geometry YAML (radius, blades, stations, airfoil)")
    r.add_argument("--rpm", type=float, nargs="+", required=True, metavar="RPM", help="rotor speeds, rev/min, in [0, 100000]")
    r.add_argument("--axial-speed-m-s", type=float, nargs="+", default=[0.0], metavar="V",
                   help="speeds of the air through the disk along the shaft, in [-1000, 1000] m/s (default 0: static)")
    r.add_argument("--edgewise-speed-m-s", type=float, nargs="+", default=[0.0], metavar="VE",
                   help="in-plane speed of the air (0: the axial BEM exactly; docs/model.md 'Edgewise flow')")
    r.add_argument("--inflow", choices=("drees", "uniform"), default="drees",
                   help="induced-velocity distribution over the disk in edgewise flow")
    r.add_argument("--density-kg-m3", type=float, metavar="RHO", help="air density (default ISA sea level, 1.225)")
    r.add_argument("--json", action="store_true", help="the points as JSON on stdout (thrust_n, torque_nm, power_w, "
                   "h_force_n, induced_velocity_m_s, advance_ratio, ct, cq, cp, efficiency, converged)")
    r.set_defaults(func=C.cmd_rotor)

    t = sub.add_parser("trim", help="steady level cruise trim with the lift rotors stopped")
    t.add_argument("--config", help="aircraft YAML (a config with a tail trims its elevator)")
    t.add_argument("--speed-m-s", type=float, required=True, metavar="V", help="cruise airspeed, m/s")
    t.add_argument("--json", action="store_true", help="the trim as JSON on stdout")
    t.set_defaults(func=C.cmd_trim)

    u = sub.add_parser("run", help="start planner + simulator (+ recorder), plan, fly, summarize")
    u.add_argument("--record", metavar="DIR", help="record everything to DIR/<UTC>_<name>/ (MCAP + .rrd)")
    u.add_argument("--name", default="run", help="the recording's name (default run)")
    u.add_argument("--real-time-factor", type=float, default=1.0, metavar="F",
                   help="sim seconds per wall second (default 1: real time)")
    u.add_argument("--physics-rate-hz", type=float, default=200.0, metavar="HZ", help="sim steps per sim second (default 200)")
    u.add_argument("--final-speed-m-s", type=float, default=0.0, metavar="V",
                   help="horizontal speed at the end, in [1, 200] m/s (default: the config's mission)")
    u.add_argument("--config", default="", help="aircraft YAML for planner and sim (default: the shipped one)")
    u.add_argument("--namespace", default="/", help="the aircraft's ROS namespace: planner, sim and recorder and all "
                   "their names move under it (e.g. /ac1; two runs with two namespaces share one ROS domain)")
    u.add_argument("--intervals", type=int, default=0, help="transcription intervals, in [10, 400] (default: the planner's)")
    u.add_argument("--fly-seconds", type=float, default=0.0, metavar="S",
                   help="stop flying after this much plan time (0 = whole plan)")
    u.add_argument("--spawn", action="store_true", help="open a Rerun viewer instead of writing the .rrd")
    u.add_argument("--closed-loop", action="store_true", help="re-plan from the flown state and track the plan")
    u.add_argument("--wind-m-s", metavar="U,W", default="",
                   help="steady wind: U along the flight direction (a headwind is negative), W up")
    u.add_argument("--gust-m-s", type=float, default=0.0, metavar="A", help="1-cosine gust amplitude (vertical: up +)")
    u.add_argument("--gust-direction", choices=["vertical", "horizontal"], default="vertical",
                   help="horizontal: a head gust")
    u.add_argument("--gust-start-s", type=float, default=0.0, metavar="T", help="gust start, plan time (s)")
    u.add_argument("--gust-length-s", type=float, default=2.0, metavar="L", help="gust duration (s, default 2)")
    u.add_argument("--turbulence", choices=["none", "light", "moderate", "severe"], default="none",
                   help="Dryden turbulence (MIL-HDBK-1797, low altitude); needs --seed")
    u.add_argument("--seed", type=int, default=None, help="the turbulence's random seed")
    u.add_argument("--mass-factor", type=float, default=1.0, help="the simulated aircraft's mass / the planner's")
    u.add_argument("--summary-json", metavar="OUT", help="write the flight's summary as JSON")
    u.set_defaults(func=C.cmd_run)

    i = sub.add_parser("info", help="topics, types, counts and duration of a recording")
    i.add_argument("recording", help="a recording folder or .mcap file")
    i.set_defaults(func=C.cmd_info)

    v = sub.add_parser("rerun", help="convert a recording (.mcap or folder) to a Rerun .rrd with its layout")
    v.add_argument("recording", help="a recording folder or .mcap file")
    v.add_argument("-o", "--output", metavar="OUT.rrd", help="the .rrd to write (default: beside the recording)")
    v.add_argument("--config", default="", help="aircraft YAML for the limit lines (default: the shipped one)")
    v.add_argument("--spawn", action="store_true", help="open a Rerun viewer instead of writing the .rrd")
    v.set_defaults(func=C.cmd_rerun)

    c = sub.add_parser("recover", help="rebuild an interrupted recording (recorder killed) into a readable bag")
    c.add_argument("recording", help="the recording folder with its NAME_0.mcap.part")
    c.set_defaults(func=C.cmd_recover)

    y = sub.add_parser("replay", help="republish a recording on its topics with the original timing")
    y.add_argument("recording", help="a recording folder or .mcap file")
    y.add_argument("--rate", type=float, default=1.0, metavar="X", help="playback speed (default 1: as recorded)")
    y.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default: all)")
    y.add_argument("--loop", action="store_true", help="start again at the end, until interrupted")
    y.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    y.add_argument("--wait-for-subscribers", type=float, default=3.0, metavar="S",
                   help="start once a subscriber matched, waiting at most S seconds (0: start at once)")
    y.set_defaults(func=C.cmd_replay)

    w = sub.add_parser("study", help="spline refinement (Fig 5), disk-loading sensitivity (Fig 6), or the "
                                     "closed- and open-loop robustness Monte Carlo")
    w.add_argument("kind", choices=["refinement", "disk-loading", "robustness"], help="which study")
    w.add_argument("--scenarios", type=int, default=100, metavar="N", help="robustness: seeded scenarios")
    w.add_argument("--seed", type=int, metavar="S", help="robustness: the study seed (default 0; needed to resume)")
    w.add_argument("--replan-rate-hz", type=float, metavar="HZ",
                   help="robustness: closed-loop re-plans per second (default: the planner node's, 5)")
    w.add_argument("--control-points", type=int, nargs="+", metavar="N",
                   help="refinement: the spline sizes, each in [4, 96] (default 4 6 … 24, the paper's)")
    w.add_argument("--config", help="aircraft YAML (default: the shipped one)")
    w.add_argument("--intervals", type=int, default=0, help="transcription intervals, in [10, 400] (default 60)")
    w.add_argument("--json", metavar="OUT", help="the study's records, written as each point finishes "
                   "(default recordings/study_<kind>.json)")
    w.add_argument("--plot", metavar="OUT.png", help="the study's figure (Fig 5 / Fig 6 / the robustness spread)")
    w.add_argument("--workers", type=int, default=0, help="local processes (default: all cores)")
    w.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port): run the sweep on that cluster")
    w.add_argument("--resume", action="store_true", help="skip the points already in the --json file")
    w.add_argument("--point-time-limit", type=float, default=0.0, metavar="S",
                   help="seconds one point's solve may take before it is recorded as failed "
                        f"(default {POINT_TIME_LIMIT_S:.0f})")
    w.set_defaults(func=C.cmd_study)
    return ap
