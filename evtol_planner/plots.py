"""Figures in the style of the paper's Fig 3 (rotor speeds and powers with the power limits)
and Fig 4 (states, angle of attack and wing lift) for a plan, optionally overlaid with a
re-simulation or a flown recording in the same schema."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .io import atomic_path
from .model.dynamics import ROTOR_GROUPS
from .model.pitch import elevator_limit_rad

GROUP_LABELS = {"lift_front": "front lift", "lift_rear": "rear lift", "cruise": "cruise"}
STATE_PANELS = [("u_m_s", "u [m/s]", 1.0), ("w_m_s", "w [m/s]", 1.0), ("theta_rad", "θ [deg]", 180 / np.pi),
                ("q_rad_s", "q [deg/s]", 180 / np.pi), ("x_m", "x [m]", 1.0), ("h_m", "h [m]", 1.0)]


def _series(data: dict, key, sub=None):
    """(time_s, values) of one series of a plan or re-simulation in the plan file's schema."""
    values = data[key] if sub is None else data[key][sub]
    return np.asarray(data["time_s"]), np.asarray(values, dtype=float)


def plot_plan(plan, aircraft, path, overlay: dict | None = None, overlay_label="re-simulated"):
    """Writes one PNG with Fig 3 (left column) and Fig 4 (right two columns) panels. The file
    appears complete or not at all (written to a temporary name, then renamed)."""
    import matplotlib

    matplotlib.use("Agg")          # headless: no display needed
    import matplotlib.pyplot as plt

    lim = aircraft.limits
    fig, axes = plt.subplots(5, 3, figsize=(14, 15), constrained_layout=True)
    title = (f"{plan.config.get('name', '')}: E = {plan.energy_j / 1e6:.3f} MJ, "
             f"T = {plan.duration_s:.2f} s, η = {100 * plan.efficiency:.2f} %")
    fig.suptitle(title)
    styles = [(plan.to_dict(), "-", "plan")] + ([(overlay, "--", overlay_label)] if overlay else [])
    # Fig 3: rotor speeds and per-rotor powers with their limits
    ax_speed, ax_lift_power, ax_cruise_power = axes[0, 0], axes[1, 0], axes[2, 0]
    for data, ls, label in styles:
        for g in ROTOR_GROUPS:
            t, om = _series(data, "rotor_speed_rad_s", g)
            ax_speed.plot(t, om, ls, label=f"{GROUP_LABELS[g]} ({label})")
        for g in ("lift_front", "lift_rear"):
            t, pw = _series(data, "power_w", g)
            ax_lift_power.plot(t, pw / 1e3, ls, label=f"{GROUP_LABELS[g]} ({label})")
        t, pw = _series(data, "power_w", "cruise")
        ax_cruise_power.plot(t, pw / 1e3, ls, label=f"cruise ({label})")
    ax_lift_power.axhline(lim.lift_power_max_w / 1e3, color="k", lw=0.8, ls=":", label="limit")
    ax_cruise_power.axhline(lim.cruise_power_max_w / 1e3, color="k", lw=0.8, ls=":", label="limit")
    ax_speed.set_ylabel("rotor speed [rad/s]")
    ax_lift_power.set_ylabel("power per lift rotor [kW]")
    ax_cruise_power.set_ylabel("cruise power [kW]")
    for ax in (ax_speed, ax_lift_power, ax_cruise_power):
        ax.legend(fontsize=7)
    # control points of the splines
    if plan.control_points:
        n = len(plan.control_points["cruise"])
        tk = np.linspace(0.0, plan.duration_s, n)
        for g in ROTOR_GROUPS:
            ax_speed.plot(tk, plan.control_points[g], "o", ms=3, color="k")
    # Fig 4: states, α and L
    panels = [axes[0, 1], axes[1, 1], axes[2, 1], axes[3, 1], axes[0, 2], axes[1, 2]]
    for ax, (key, label, scale) in zip(panels, STATE_PANELS):
        for data, ls, name in styles:
            t, v = _series(data, "states", key)
            ax.plot(t, v * scale, ls, label=name)
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    pitch_deg = np.degrees(lim.pitch_max_rad)
    axes[2, 1].axhline(pitch_deg, color="k", lw=0.8, ls=":")
    axes[2, 1].axhline(-pitch_deg, color="k", lw=0.8, ls=":")
    for data, ls, name in styles:
        t, a = _series(data, "alpha_rad")
        axes[2, 2].plot(t[:len(a)], np.degrees(a), ls, label=name)
        t, lift = _series(data, "lift_n")
        axes[3, 2].plot(t[:len(lift)], lift / 1e3, ls, label=name)
    axes[2, 2].set_ylabel("α [deg]")
    axes[3, 2].set_ylabel("wing lift L [kN]")
    _authority_panels(axes[4, 0], axes[4, 1], plan, aircraft)
    if plan.elevator_rad is not None:
        for data, ls, name in styles:
            if data.get("elevator_rad") is not None:
                t, d = _series(data, "elevator_rad")
                axes[4, 2].plot(t[:len(d)], np.degrees(d), ls, label=name)
        limit = np.degrees(elevator_limit_rad(aircraft))
        axes[4, 2].axhline(limit, color="k", lw=0.8, ls=":")
        axes[4, 2].axhline(-limit, color="k", lw=0.8, ls=":")
        tk = np.linspace(0.0, plan.duration_s, len(plan.elevator_control_points_rad))
        axes[4, 2].plot(tk, np.degrees(plan.elevator_control_points_rad), "o", ms=3, color="k")
        axes[4, 2].set_ylabel("elevator δ_e [deg]")
        axes[4, 2].legend(fontsize=7)
    else:
        axes[4, 2].axis("off")
    axes[3, 0].axis("off")
    axes[3, 0].text(0.0, 0.9, "\n".join(_summary_lines(plan, overlay)), va="top", family="monospace", fontsize=9)
    for ax in axes.flat:
        if ax.has_data():
            ax.set_xlabel("time [s]")
            ax.grid(alpha=0.3)
    path = Path(path)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def _authority_panels(ax_moment, ax_share, plan, aircraft):
    """Pitch control along the plan (pitch_authority.py): the moment the plan takes from the
    controls and what they could give in each direction; the share of differential thrust."""
    from .pitch_authority import pitch_authority
    a = pitch_authority(aircraft, plan)
    t = a["time_s"]
    used = a["rotor_moment_nm"] + a["elevator_moment_nm"]
    ax_moment.fill_between(t, (used - a["nose_down_reserve_nm"]) / 1e3, (used + a["nose_up_reserve_nm"]) / 1e3,
                           alpha=0.25, label="authority (lift rotors + elevator)")
    ax_moment.plot(t, used / 1e3, "-", label="used by the plan")
    ax_moment.set_ylabel("pitch control moment [kN·m]")
    ax_moment.legend(fontsize=7)
    ax_share.plot(t, a["rotor_share"], "-", label="differential thrust")
    ax_share.plot(t, 1 - a["rotor_share"], "--", label="elevator")
    ax_share.set_ylim(-0.05, 1.05)
    ax_share.set_ylabel("share of the control moment")
    ax_share.legend(fontsize=7)


def _summary_lines(plan, overlay):
    s = plan.solver
    lines = [f"E       {plan.energy_j / 1e6:8.3f} MJ", f"T       {plan.duration_s:8.2f} s",
             f"η       {100 * plan.efficiency:8.2f} %", f"V_f     {plan.final_speed_m_s:8.2f} m/s",
             f"x_f     {plan.states['x_m'][-1]:8.1f} m"]
    if s.get("status"):
        lines.append(f"IPOPT   {s['status']}, {s.get('iterations')} it")
    if overlay:
        lines += ["", "re-simulated:", f"E       {overlay['energy_j'] / 1e6:8.3f} MJ",
                  f"V_f     {overlay['final_speed_m_s']:8.2f} m/s",
                  f"h_f     {overlay['states']['h_m'][-1]:8.2f} m"]
    return lines
