"""The peer check's figure (issue 29 item 6): this project's PPO and ManiSkill's own ppo_cpu.py on one task,
deterministic test success vs env steps, both sides' "lifted / reached at some step" and "at the end".

    python scripts/plot_peer_check.py --ours results/diagnosis/peer_check/peer_ppo/pushcube/seed_0 \
        --peer results/diagnosis/peer_check/maniskill_ppo_cpu_pushcube_seed0.jsonl --out docs/figures/peer_check_pushcube.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ours", type=Path, required=True, help="a result folder (metrics.json with test_curve)")
    ap.add_argument("--peer", type=Path, required=True, help="scripts/peer_check_log.py output (JSON lines)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--title", default="")
    args = ap.parse_args(argv)
    try:
        m = json.loads((args.ours / "metrics.json").read_text())
        peer = [json.loads(x) for x in args.peer.read_text().splitlines() if x.strip()]
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    tc = m.get("test_curve") or []
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    steps = [r["step"] / 1e3 for r in tc]
    ax.plot(steps, [100 * r["test_success_rate"] for r in tc], "o-", color="tab:blue",
            label=f"AdaDex PPO: success at some step ({m.get('test_episodes')} episodes per test)")
    ax.plot(steps, [100 * r["test_held_rate"] for r in tc], "o--", color="tab:blue", alpha=0.6,
            label="AdaDex PPO: success at the last step")
    ps = [r["step"] / 1e3 for r in peer]
    ax.plot(ps, [100 * r["eval_success_once"] for r in peer], "s-", color="tab:orange",
            label=f"ManiSkill ppo_cpu.py: success_once ({int(float(peer[0].get('eval_episodes', 16)))} episodes per eval)")
    ax.plot(ps, [100 * r["eval_success_at_end"] for r in peer], "s--", color="tab:orange", alpha=0.6,
            label="ManiSkill ppo_cpu.py: success_at_end")
    ax.axhline(80, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("deterministic test success (%)")
    ax.set_ylim(-3, 103)
    ax.ticklabel_format(axis="both", useOffset=False, style="plain")
    ax.set_title(args.title or f"Peer check on {m.get('env')}: seed {m.get('seed')}, "
                 f"{m.get('total_steps')} steps (ours) / {int(peer[-1]['step'])} (ManiSkill, stopped)", fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
