"""Test doubles shared by the skills/deploy tests: a kinematic fake env and a local chat-completions server.

The fake env speaks the slice of the adadex.envs contract that adadex.skills uses (reset, step,
evaluate()["obj_pose"], set_pose_noise, agent.robot active joints + qpos, set_actuated_targets,
get_obs, render_rgb_array). It has no tests of its own.
"""

from __future__ import annotations

import base64
import io
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import torch

from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS, expand_hand

LYING_Q = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # 90 deg about y: object z horizontal


class _Joint:
    def __init__(self, name: str) -> None:
        self.name = name


class _Robot:
    """Active joints in a scrambled order, so name mapping is exercised."""

    def __init__(self) -> None:
        self.order = list(REFERENCE_JOINTS[::-1])
        self.q = np.zeros(17)

    def get_active_joints(self):
        return [_Joint(n) for n in self.order]

    def get_qpos(self):
        return torch.as_tensor(self.q[[REFERENCE_JOINTS.index(n) for n in self.order]], dtype=torch.float32)[None]


class FakeEnv:
    """Kinematic stand-in: joints follow targets with a first-order lag; the object rises once the fingers
    are closed (mean flexor q1 > 1.0) and the env's task orientation matches the object's."""

    def __init__(self, task: str, seed=None, render_mode=None) -> None:
        self.task = task
        self.lying_task = task.endswith("lying")
        self.agent = type("Agent", (), {})()
        self.agent.robot = _Robot()
        self.sigma = 0.0
        self.obj = np.zeros(7)
        self.target13 = np.zeros(13)
        self.steps = 0
        self.closed = False

    @property
    def unwrapped(self):
        return self

    def set_pose_noise(self, sigma):
        self.sigma = float(sigma)

    def reset(self, seed=None, options=None):
        rng = np.random.default_rng(seed)
        u = rng.uniform(-1, 1, 3) * self.sigma
        yaw = u[2] * np.deg2rad(30)
        qyaw = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        q = _qmul(qyaw, LYING_Q) if self.lying_task else qyaw
        self.obj = np.concatenate([[u[0] * 0.05, u[1] * 0.05, 0.05 if self.lying_task else 0.125], q])
        self.agent.robot.q = np.zeros(17)
        self.agent.robot.q[7:] = expand_hand(np.zeros(6))
        self.target13 = self.agent.robot.q[[REFERENCE_JOINTS.index(n) for n in ACTUATED_JOINTS]].copy()
        self.steps = 0
        return self.get_obs(), {}

    def set_object_pose(self, pose):
        self.obj = np.asarray(pose, dtype=np.float64).reshape(7).copy()

    def set_actuated_targets(self, target13, env_idx=None):
        self.target13 = np.asarray(target13, dtype=np.float64).reshape(13).copy()

    def get_obs(self):
        return torch.as_tensor(np.concatenate([self.agent.robot.q, self.obj]), dtype=torch.float32)[None]

    def evaluate(self):
        return {"obj_pose": torch.as_tensor(self.obj, dtype=torch.float32)[None]}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(13)
        self.target13 = self.target13 + np.clip(a, -0.1, 0.1)
        q = self.agent.robot.q
        act = [REFERENCE_JOINTS.index(n) for n in ACTUATED_JOINTS]
        cur = q[act]
        cur = cur + 0.6 * (self.target13 - cur)
        q[:7] = cur[:7]
        q[7:] = expand_hand(cur[7:])
        self.steps += 1
        lying_obj = abs(_up_z(self.obj[3:])) < 0.7
        if float(np.mean(cur[9:])) > 1.0 and lying_obj == self.lying_task:
            self.obj[2] += 0.01
        return self.get_obs(), torch.zeros(1), torch.zeros(1, dtype=torch.bool), torch.zeros(1, dtype=torch.bool), {}

    def render_rgb_array(self):
        """Green for a standing object, red for a lying one (the fake VLM server reads the colour)."""
        img = np.zeros((1, 32, 32, 3), dtype=np.uint8)
        img[..., 0 if abs(_up_z(self.obj[3:])) < 0.7 else 1] = 200
        return torch.as_tensor(img)

    def close(self):
        pass


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _up_z(q):
    w, x, y, z = q
    return 1 - 2 * (x * x + y * y)


def fake_factory(task, seed=None, render_mode=None):
    return FakeEnv(task, seed=seed, render_mode=render_mode)


def fake_reference(name: str) -> np.ndarray:
    """[40, 17] synthetic reference: arm still, hand closes over the first half, then holds."""
    t = np.linspace(0, 1, 40)
    flex = np.clip(t * 2, 0, 1) * 1.5
    hand6 = np.stack([0.3 * flex, 0.5 * flex, flex, flex, flex, flex], -1)
    arm = np.tile(np.linspace(0, 0.3, 7), (40, 1)) * t[:, None]
    return np.concatenate([arm, expand_hand(hand6)], -1)


# ---------------------------------------------------------------- fake chat-completions server


def decide(text: str, image_url: str | None) -> int:
    """Keyword rules: lying (from the image colour or the text) -> 3; 'bottom' -> 1; otherwise 2."""
    lying = "is lying" in text
    if image_url:
        from PIL import Image

        png = base64.b64decode(image_url.split(",", 1)[1])
        a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
        lying = a[..., 0].mean() > a[..., 1].mean()
    instr = text.split("Instruction from the person:", 1)[-1].split("\n", 1)[0].lower()
    if lying:
        return 3
    return 1 if ("bottom" in instr or "base" in instr) else 2


class FakeVLMServer:
    """POST /v1/chat/completions on 127.0.0.1:<free port>. `script` (list) overrides the next replies;
    an entry may be a string (message content), an int (HTTP status), a tuple (status, content type,
    raw body bytes) or {"trickle": body bytes, "delay": s} (sent one byte per delay). At most `max_requests` served."""

    def __init__(self, max_requests: int = 2000) -> None:
        self.script: list = []
        self.requests: list[dict] = []
        self.max_requests = max_requests
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):  # quiet
                pass

            def do_POST(self):
                n = int(self.headers.get("Content-Length", 0))
                body = json.loads(self.rfile.read(n) or b"{}")
                if self.path != "/v1/chat/completions" or len(outer.requests) >= outer.max_requests:
                    return self._send(404 if self.path != "/v1/chat/completions" else 429, {"error": {"message": "no"}})
                outer.requests.append({"body": body, "auth": self.headers.get("Authorization")})
                user = next(m for m in body["messages"] if m["role"] == "user")
                parts = user["content"] if isinstance(user["content"], list) else [{"type": "text", "text": user["content"]}]
                text = "\n".join(p.get("text", "") for p in parts if p.get("type") == "text")
                img = next((p["image_url"]["url"] for p in parts if p.get("type") == "image_url"), None)
                if outer.script:
                    item = outer.script.pop(0)
                    if isinstance(item, dict):  # {"trickle": bytes, "delay": s}: one byte each delay seconds
                        return self._send_trickle(item["trickle"], float(item.get("delay", 0.5)))
                    if isinstance(item, tuple):  # (status, content type, raw body): an error page, a proxy, ...
                        return self._send_raw(*item)
                    if isinstance(item, int):
                        return self._send(item, {"error": {"message": "scripted", "type": "server_error"}})
                    content = item
                else:
                    k = decide(text, img)
                    content = json.dumps({"skill": k, "rationale": f"Rule-based fake chose {k}. It reads keywords."})
                self._send(200, {"id": "chatcmpl-fake", "object": "chat.completion", "created": 0,
                                 "model": body.get("model", "fake"),
                                 "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                                              "finish_reason": "stop"}],
                                 "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2}})

            def _send(self, code, obj):
                self._send_raw(code, "application/json", json.dumps(obj).encode())

            def _send_trickle(self, data, delay):
                import time

                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                try:
                    for i in range(len(data)):
                        self.wfile.write(data[i:i + 1])
                        self.wfile.flush()
                        time.sleep(delay)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up: what the test wants
                    pass

            def _send_raw(self, code, content_type, data):
                self.send_response(code)
                self.send_header("Content-Type", content_type)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()
