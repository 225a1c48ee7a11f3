"""A recording (MCAP) as a headless Rerun recording (.rrd) with a blueprint laid out like the
paper's Fig 3 (rotor speeds and powers with the limits) and Fig 4 (states, α, L), plan vs flown,
the x–h trajectory and the aircraft pose; in closed loop every re-plan beside them. Reads with bag.py, so no ROS is needed."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .bag import iter_messages, recording_info

GROUPS = ("lift_front", "lift_rear", "cruise")
STATES = (("u_m_s", "u [m/s]"), ("w_m_s", "w [m/s]"), ("theta_rad", "θ [rad]"), ("q_rad_s", "q [rad/s]"),
          ("x_m", "x [m]"), ("h_m", "h [m]"), ("alpha_rad", "α [rad]"), ("lift_n", "L [N]"))
PLAN_COLOR, FLOWN_COLOR, LIMIT_COLOR, REPLAN_COLOR = [120, 120, 255], [255, 140, 0], [220, 40, 40], [150, 150, 150]


def collect(path):
    """The first plan, the re-plans after it (closed loop: ``start_time_s`` > 0), flown states
    and rotor telemetry from a recording, found by message type (under any namespace)."""
    plans, states, rotors = [], [], []
    wanted = {"evtol_msgs/msg/TransitionPlan", "evtol_msgs/msg/AircraftState", "evtol_msgs/msg/RotorTelemetry"}
    topics = [t.topic for t in recording_info(path).topics if t.type_name in wanted]
    for _, type_name, log_ns, msg in iter_messages(path, topics=topics):
        if type_name == "evtol_msgs/msg/TransitionPlan":
            if getattr(msg, "start_time_s", 0.0) <= 0.0:
                plans = []            # a new execution starts over
            plans.append(msg)
        elif type_name == "evtol_msgs/msg/AircraftState":
            if msg.plan_time_s >= 0:          # flown, not the sim's held hover before a stream
                states.append([msg.time_s] + [getattr(msg, k) for k, _ in STATES])
        else:
            rotors.append([log_ns] + [getattr(msg, f"{g}_{f}") for g in GROUPS for f in ("speed_rad_s", "power_w")])
    plan, replans = (plans[0], plans[1:]) if plans else (None, [])
    return plan, replans, np.array(states).reshape(-1, 1 + len(STATES)), np.array(rotors).reshape(-1, 7)


def blueprint():
    import rerun.blueprint as rrb

    def series(origin, name):
        return rrb.TimeSeriesView(origin=origin, name=name)

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(series("/rotor_speed", "Rotor speeds [rad/s] (Fig 3)"),
                           series("/rotor_power", "Power per rotor [W] with limits (Fig 3)")),
            rrb.Grid(*[series(f"/state/{k}", label + " (Fig 4)") for k, label in STATES]),
            rrb.Horizontal(rrb.Spatial2DView(origin="/trajectory", name="Trajectory x–h (h up)"),
                           rrb.Spatial3DView(origin="/aircraft", name="Aircraft pose")),
            row_shares=[1, 2, 1]),
        collapse_panels=True)


def export_rrd(path, out_rrd, spawn=False, limits=None) -> Path:
    """Writes ``out_rrd`` (or opens a viewer with ``spawn``); ``limits``: (lift W, cruise W)."""
    import rerun as rr

    plan, replans, states, rotors = collect(path)
    rec = rr.RecordingStream("evtol_transition")
    out_rrd = Path(out_rrd)
    if spawn:
        rec.spawn(default_blueprint=blueprint())
    else:
        out_rrd.parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(out_rrd), default_blueprint=blueprint())

    def line(entity, color, name):
        rec.log(entity, rr.SeriesLines(colors=[color], names=[name]), static=True)

    def columns(entity, t, values):
        rec.send_columns(entity, indexes=[rr.TimeColumn("time", duration=np.asarray(t, float))],
                         columns=rr.Scalars.columns(scalars=np.asarray(values, float)))

    if plan is not None and len(plan.time_s):
        t = np.asarray(plan.time_s)
        for g in GROUPS:
            line(f"rotor_speed/{g}/plan", PLAN_COLOR, f"{g} plan")
            columns(f"rotor_speed/{g}/plan", t, getattr(plan, f"{g}_rad_s"))
            line(f"rotor_power/{g}/plan", PLAN_COLOR, f"{g} plan")
            columns(f"rotor_power/{g}/plan", t, getattr(plan, f"{g}_power_w"))
        for k, label in STATES:
            line(f"state/{k}/plan", PLAN_COLOR, "plan")
            columns(f"state/{k}/plan", t, getattr(plan, k))
        rec.log("trajectory/plan", rr.LineStrips2D([np.c_[plan.x_m, -np.asarray(plan.h_m)]], colors=[PLAN_COLOR],
                                                   labels=["plan"]), static=True)
        if limits is not None:
            for name, value in zip(("lift", "cruise"), limits):
                line(f"rotor_power/limit_{name}", LIMIT_COLOR, f"{name} limit")
                columns(f"rotor_power/limit_{name}", [t[0], t[-1]], [value, value])
    if replans:
        # every re-plan from where it started: its altitude and speed on the execution's time
        # axis, and its path in x–h from the flown position at its start
        x_flown = (lambda t: np.interp(t, states[:, 0], states[:, 5])) if len(states) else (lambda t: 0.0)
        strips = []
        for k, r in enumerate(replans):
            t = r.start_time_s + np.asarray(r.time_s)
            for key in ("h_m", "u_m_s"):
                line(f"state/{key}/replans/{k}", REPLAN_COLOR, f"re-plan {k + 1}")
                columns(f"state/{key}/replans/{k}", t, getattr(r, key))
            strips.append(np.c_[x_flown(r.start_time_s) + np.asarray(r.x_m), -np.asarray(r.h_m)])
        rec.log("trajectory/replans", rr.LineStrips2D(strips, colors=[REPLAN_COLOR] * len(strips),
                                                      labels=[f"re-plan {k + 1}" for k in range(len(strips))]),
                static=True)
    if len(states):
        t = states[:, 0]
        for i, (k, _) in enumerate(STATES):
            line(f"state/{k}/flown", FLOWN_COLOR, "flown")
            columns(f"state/{k}/flown", t, states[:, 1 + i])
        x, h, theta = states[:, 5], states[:, 6], states[:, 3]
        rec.log("trajectory/flown", rr.LineStrips2D([np.c_[x, -h]], colors=[FLOWN_COLOR], labels=["flown"]), static=True)
        rec.log("aircraft/body", rr.Boxes3D(half_sizes=[[4.0, 0.6, 0.6]], colors=[FLOWN_COLOR]), static=True)
        for i, th in enumerate(theta):   # pitch up (θ > 0) is nose up: rotation about −y in x-right, z-up
            rec.set_time("time", duration=float(t[i]))
            rec.log("aircraft", rr.Transform3D(translation=[x[i], 0.0, h[i]],
                                               rotation=rr.RotationAxisAngle(axis=[0, -1, 0], radians=float(th))))
    if len(rotors) and len(states):
        # rotor telemetry carries no sim time: place it on the state timeline by arrival order
        t_rot = np.interp(np.arange(len(rotors)), np.linspace(0, len(rotors) - 1, len(states)), states[:, 0])
        for j, g in enumerate(GROUPS):
            line(f"rotor_speed/{g}/flown", FLOWN_COLOR, f"{g} flown")
            columns(f"rotor_speed/{g}/flown", t_rot, rotors[:, 1 + 2 * j])
            line(f"rotor_power/{g}/flown", FLOWN_COLOR, f"{g} flown")
            columns(f"rotor_power/{g}/flown", t_rot, rotors[:, 2 + 2 * j])
    rec.flush()
    if not spawn:
        rec.disconnect()
    return out_rrd
