"""`python -m adadex.skills` refuses bad input with one line and exit status 2 (issue 15 item 7)."""

import json
import sys

import numpy as np
import pytest
from warm_python import run_python


def run(*args, env=None, timeout=60):
    return run_python([sys.executable, "-m", "adadex.skills", *args], timeout=timeout, env=env)


def one_line_error(out, match):
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    err = out.stderr.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in err, err
    assert match in err, err
    assert out.stdout == ""


@pytest.mark.parametrize("args, match", [
    (["--instruction", ""], "empty instruction"),
    (["--instruction", "   \t "], "empty instruction"),
    (["--instruction", "grab the top", "--seed", "-1"], "--seed"),
    (["--instruction", "grab the top", "--retries", "-5", "--backend", "vlm"], "--retries"),
    (["--instruction", "grab the top", "--timeout", "-1", "--backend", "vlm"], "--timeout"),
    (["--instruction", "grab the top", "--timeout", "nan"], "--timeout"),
    (["--instruction", "grab the top", "--seed", "abc"], "invalid int"),
    (["--instruction", "grab the top", "--scene", "sideways"], "invalid choice"),
    (["--instruction", "x" * 114_000], "at most 2000"),
    (["--instruction", "grab the top", "--image", "/nonexistent/scene.png"], "no such file"),
    (["--instruction", "grab the top"], "--scene"),
])
def test_select_refuses(args, match):
    one_line_error(run("select", "--scene", "standing", *args) if "--scene" not in args and match != "--scene"
                   else run("select", *args), match)


def test_non_png_and_broken_png(tmp_path):
    jpg = tmp_path / "scene.jpg"
    from PIL import Image

    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(jpg, format="JPEG")
    one_line_error(run("select", "--instruction", "grab the top", "--scene", "standing", "--image", str(jpg)),
                   "not a PNG")
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage")
    one_line_error(run("select", "--instruction", "grab the top", "--scene", "standing", "--image", str(bad)),
                   "broken PNG")
    one_line_error(run("select", "--instruction", "grab the top", "--scene", "standing", "--image", str(tmp_path)),
                   "not a file")
    png = tmp_path / "scene.png"
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(png)
    out = run("select", "--instruction", "grab the top", "--scene", "standing", "--image", str(png))
    assert out.returncode == 0 and json.loads(out.stdout)["skill"] == "bleach_upper_middle"


def test_protocol_refuses_bad_numbers():
    one_line_error(run("protocol", "--executor", "none", "--trials", "0"), "--trials")
    one_line_error(run("protocol", "--executor", "none", "--seed", "-3"), "--seed")


def test_select_hard_instructions():
    for text, want in (("I'll take the cap; you take the bottom.", "bleach_bottom"),
                       ("anywhere but the bottom", "bleach_upper_middle")):
        out = run("select", "--instruction", text, "--scene", "standing")
        assert out.returncode == 0, out.stderr
        d = json.loads(out.stdout)
        assert d["skill"] == want and "Words that decided it" in d["rationale"]


def test_vlm_cli_html_body_and_guard(skills_fakes):
    env = {"PATH": "/usr/bin:/bin", "OPENAI_API_KEY": "k"}
    with skills_fakes.FakeVLMServer() as srv:
        srv.script = [(200, "text/html", b"<!doctype html><title>proxy</title>")]
        out = run("select", "--backend", "vlm", "--base-url", srv.url, "--retries", "0", "--instruction", "grab the top",
                  "--scene", "standing", env=env)
        one_line_error(out, "HTML page")
        srv.script = ['{"skill": "bleach_lying", "rationale": "Lying."}']
        out = run("select", "--backend", "vlm", "--base-url", srv.url, "--instruction", "grab the top", "--scene",
                  "standing", env=env)
        assert out.returncode == 0, out.stderr
        d = json.loads(out.stdout)
        assert d["skill"] == "bleach_upper_middle" and d["details"]["guard"]["overridden"] == "bleach_lying"


def test_evalset_cli(tmp_path):
    out = run("evalset", "--split", "dev", "--out", str(tmp_path / "e.json"))
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["n"] == 50 and d["accuracy"] == 1.0
    saved = json.loads((tmp_path / "e.json").read_text())
    assert saved["git_commit"] and saved["command"].startswith("python -m adadex.skills evalset")
    one_line_error(run("evalset", "--split", "nope"), "unknown split")


def test_evalset_own_file(tmp_path):
    f = tmp_path / "mine.jsonl"
    f.write_text('{"instruction": "anywhere but the top", "scene": "standing", "expected": "bleach_bottom"}\n'
                 '{"instruction": "grab the top", "scene": "lying", "accepted": ["bleach_lying"]}\n')
    out = run("evalset", "--set", str(f))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["accuracy"] == 1.0
    f.write_text('{"instruction": "x"}\n')
    one_line_error(run("evalset", "--set", str(f)), "needs instruction, scene and accepted")
