"""Human vs robot fingertips over time, and the per-frame residuals, for one reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adadex.demos.human_demo import HumanDemo
from adadex.retarget.kinematics import robot_kinematics
from adadex.retarget.reference import RobotReference
from adadex.robot import FINGERS

COLORS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")


def robot_tips_world(ref: RobotReference) -> np.ndarray:
    k = robot_kinematics()
    out = np.empty((ref.num_frames, 5, 3))
    for t in range(ref.num_frames):
        _, tips = k.fk(ref.qpos[t])
        out[t] = [tip.translation for tip in tips]
    return out


def plot_reference(ref: RobotReference, demo: HumanDemo, out: str | Path, dpi: int = 60) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    human = demo.fingertips
    robot = robot_tips_world(ref)
    t = np.arange(ref.num_frames) / ref.fps
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, c, label in zip(axes.flat[:3], range(3), ("x", "y", "z")):
        for i, f in enumerate(FINGERS):
            ax.plot(t, human[:, i, c], "--", color=COLORS[i], lw=1.2)
            ax.plot(t, robot[:, i, c], "-", color=COLORS[i], lw=1.5, label=f)
        ax.set_ylabel(f"fingertip {label} (m, table frame)")
    ax = axes.flat[3]
    err = np.linalg.norm(robot - human, axis=-1) * 1e3
    for i, f in enumerate(FINGERS):
        ax.plot(t, err[:, i], color=COLORS[i], lw=1.2, label=f)
    ax.plot(t, ref.ik_err_pos * 1e3, "k:", lw=1.5, label="IK pos (mm)")
    ax.plot(t, np.degrees(ref.ik_err_rot) * 10, "k-.", lw=1.0, label="IK rot (0.1 deg)")
    ax.set_ylabel("fingertip error (mm)")
    for a in axes.flat:
        a.axvline(ref.pregrasp_index / ref.fps, color="0.5", lw=0.8)
        a.grid(alpha=0.3)
    for a in axes[1]:
        a.set_xlabel("time (s)")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, lw=2) for c in COLORS]
    handles += [Line2D([], [], color="k", ls="-"), Line2D([], [], color="k", ls="--"),
                Line2D([], [], color="k", ls=":"), Line2D([], [], color="k", ls="-.")]
    labels = list(FINGERS) + ["robot", "human", "IK pos err (mm)", "IK rot err (0.1 deg)"]
    fig.legend(handles, labels, loc="upper center", ncol=9, fontsize=8, bbox_to_anchor=(0.5, 0.955), frameon=False)
    fig.suptitle(
        f"{ref.name}: fingertip err mean {1e3 * ref.fingertip_err.mean():.1f} mm, "
        f"max IK err {1e3 * ref.ik_err_pos.max():.2f} mm / {np.degrees(ref.ik_err_rot.max()):.2f} deg "
        f"(grey line: pre-grasp frame {ref.pregrasp_index})",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
