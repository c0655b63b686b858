"""scripts/peer_check_log.py: ManiSkill's ppo_cpu.py stdout -> one JSON row per evaluation (issue 29 item 6)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "peer_check_log.py"
LOG = """####
Epoch: 1, global_step=0
Evaluating
Evaluated 800 steps resulting in 16 episodes
eval_success_once_mean=0.0
eval_success_at_end_mean=0.0
model saved to runs/x/ckpt_1.pt
SPS: 4
Epoch: 2, global_step=3200
SPS: 80
Epoch: 17, global_step=51200
Evaluating
Evaluated 800 steps resulting in 16 episodes
eval_success_once_mean=0.875
eval_return_mean=30.5
eval_success_at_end_mean=0.8125
Epoch: 18, global_step=54400
Evaluating
"""


def _module():
    spec = importlib.util.spec_from_file_location("peer_check_log", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_one_row_per_evaluation_with_its_step(tmp_path, capsys):
    mod = _module()
    assert mod.parse(LOG) == [{"step": 0, "eval_success_once": 0.0, "eval_success_at_end": 0.0},
                              {"step": 51200, "eval_success_once": 0.875, "eval_return": 30.5,
                               "eval_success_at_end": 0.8125}]  # the cut-off last block is no row
    (tmp_path / "log").write_text(LOG)
    assert mod.main([str(tmp_path / "log"), "--out", str(tmp_path / "o.jsonl"), "--meta", "seed=0"]) == 0
    rows = [json.loads(x) for x in (tmp_path / "o.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [0, 51200] and rows[1]["seed"] == "0"
    (tmp_path / "empty").write_text("Epoch: 1, global_step=0\n")
    assert mod.main([str(tmp_path / "empty"), "--out", str(tmp_path / "e.jsonl")]) == 2
    assert "no evaluation" in capsys.readouterr().err and not (tmp_path / "e.jsonl").exists()
