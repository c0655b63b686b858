"""VLM selector: any OpenAI-compatible chat-completions server, sent the camera image + instruction + skills.

Configuration (explicit arguments win over the environment):
  base_url  ADADEX_VLM_BASE_URL (or OPENAI_BASE_URL)   e.g. http://127.0.0.1:8000/v1
  model     ADADEX_VLM_MODEL                             default "gpt-4o" (project choice; the paper used GPT-4)
  api_key   OPENAI_API_KEY (or ADADEX_VLM_API_KEY)
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adadex.skills.library import Scene, Skill, SkillLibrary
from adadex.skills.offline import guard_selection
from adadex.skills.selectors import Selection, SelectorError, check_instruction, skill_list

DEFAULT_MODEL = "gpt-4o"

SYSTEM_PROMPT = (
    "You choose grasping skills for a robot with a five-fingered hand. You are shown a picture of the "
    "scene, a request from a person and a numbered list of skills. First make sure the chosen skill can "
    "actually succeed for the object as it lies in the picture; then follow the person's preference as "
    "closely as the feasible skills allow. Answer only with a JSON object of the form "
    '{"skill": <number>, "rationale": "<at most three sentences>"}.'
)


@dataclass
class VLMConfig:
    base_url: str | None = None
    model: str = DEFAULT_MODEL
    api_key: str | None = None
    timeout: float = 30.0  # seconds per request: the whole reply, not each read (a server trickling bytes is cut)
    max_reply_bytes: int = 1_000_000  # [ours] a longer reply body is refused (a chat completion is a few kB)
    max_retries: int = 2  # extra attempts after a malformed reply or a failed request
    temperature: float = 0.0
    max_tokens: int = 300
    json_mode: bool = False  # also send response_format={"type": "json_object"} (not every server has it)

    @classmethod
    def from_env(cls, **overrides: Any) -> VLMConfig:
        env = os.environ
        cfg = cls(
            base_url=overrides.pop("base_url", None) or env.get("ADADEX_VLM_BASE_URL") or env.get("OPENAI_BASE_URL"),
            model=overrides.pop("model", None) or env.get("ADADEX_VLM_MODEL") or DEFAULT_MODEL,
            api_key=overrides.pop("api_key", None) or env.get("OPENAI_API_KEY") or env.get("ADADEX_VLM_API_KEY"),
        )
        for k, v in overrides.items():
            if not hasattr(cfg, k):
                raise SelectorError(f"unknown VLM setting {k!r}")
            if v is not None:
                setattr(cfg, k, v)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """One-line SelectorError for a setting that cannot work (negative timeout or retries, ...)."""
        t = self.timeout
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 < float(t) < float("inf")):
            raise SelectorError(f"VLM timeout must be a number of seconds > 0, got {t!r}")
        r = self.max_retries
        if isinstance(r, bool) or not isinstance(r, int) or r < 0:
            raise SelectorError(f"VLM retries must be an integer >= 0, got {r!r}")
        m = self.max_reply_bytes
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise SelectorError(f"VLM max_reply_bytes must be an integer >= 1, got {m!r}")
        if isinstance(self.max_tokens, bool) or not isinstance(self.max_tokens, int) or self.max_tokens < 1:
            raise SelectorError(f"VLM max_tokens must be an integer >= 1, got {self.max_tokens!r}")

    def check(self) -> None:
        if not self.api_key:
            raise SelectorError("VLM backend: no API key (set OPENAI_API_KEY, or use --backend offline)")
        if not self.base_url:
            raise SelectorError("VLM backend: no server set (set ADADEX_VLM_BASE_URL, e.g. http://host:port/v1)")


# ---------------------------------------------------------------- prompt


def image_data_url(image: Any) -> str | None:
    """PNG data URL from a path, PNG bytes, a PIL image or an HxWx3/4 uint8 array; None passes through."""
    if image is None:
        return None
    if isinstance(image, (str, Path)):
        p = Path(image)
        if not p.is_file():
            raise SelectorError(f"image not found: {p}")
        data = p.read_bytes()
        if not data.startswith(b"\x89PNG"):
            data = _to_png(_load_pil(p))
    elif isinstance(image, (bytes, bytearray)):
        data = bytes(image)
    else:
        data = _to_png(image)
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _load_pil(p: Path) -> Any:
    from PIL import Image

    try:
        return Image.open(p).convert("RGB")
    except Exception as e:
        raise SelectorError(f"cannot read image {p}: {type(e).__name__}") from None


def _to_png(image: Any) -> bytes:
    from PIL import Image

    if not isinstance(image, Image.Image):
        if hasattr(image, "detach"):
            image = image.detach().cpu().numpy()
        a = np.asarray(image)
        if a.ndim == 4:
            a = a[0]
        if a.dtype != np.uint8:
            a = np.clip(a * (255.0 if a.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
        if a.ndim != 3 or a.shape[-1] not in (3, 4):
            raise SelectorError(f"image must be HxWx3 or HxWx4, got shape {list(a.shape)}")
        image = Image.fromarray(a)
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


def build_messages(instruction: str, skills: list[Skill], image_url: str | None, scene: Scene) -> list[dict]:
    lines = [f"Instruction from the person: {instruction.strip() or '(none)'}", "", "Skills:"]
    lines += [f"{i + 1}. {s.description}" for i, s in enumerate(skills)]
    if image_url is None and scene.orientation is not None:
        lines += ["", f"No picture is available; the simulator reports that the {scene.object or 'object'} is "
                      f"{scene.orientation}."]
    lines += ["", f"Reply with the number (1-{len(skills)}) of the skill to execute and your rationale, as JSON."]
    content: list[dict] = [{"type": "text", "text": "\n".join(lines)}]
    if image_url is not None:
        content.append({"type": "image_url", "image_url": {"url": image_url}})
    return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": content}]


# ---------------------------------------------------------------- reply parsing


def _three_sentences(text: str) -> str:
    parts = re.split(r"(?<=[.!?])\s+", " ".join(str(text).split()))
    return " ".join(parts[:3]).strip()


def _name_index(value: str, names: list[str] | None) -> int | None:
    """0-based index of a skill named by `value` ("bleach_bottom", "Bleach bottom", "bleach-bottom"), else None."""
    if not names:
        return None
    key = re.sub(r"[\s\-]+", "_", value.strip().strip("'\"`").lower())
    hits = [i for i, n in enumerate(names) if n.lower() == key]
    return hits[0] if hits else None


def _names_in_text(text: str, names: list[str] | None) -> list[int]:
    if not names:
        return []
    low = text.lower()
    pats = [r"[\s_\-]+".join(re.escape(w) for w in re.split(r"[\s_\-]+", n.lower()) if w) for n in names]
    return [i for i, p in enumerate(pats) if re.search(rf"(?<![a-z0-9_]){p}(?![a-z0-9_])", low)]


def parse_reply(text: str | None, num_skills: int, names: list[str] | None = None) -> tuple[int, str]:
    """(0-based index, rationale) from a reply: JSON (possibly fenced / embedded) with a skill number or
    name, 'Skill 2', a bare number, or a text naming exactly one skill (`names`: the skill names in order).

    Raises ValueError when no valid skill can be read.
    """
    if not text or not str(text).strip():
        raise ValueError("empty reply")
    text = str(text).strip()
    cands = [text]
    cands += re.findall(r"```(?:json)?\s*(.*?)```", text, flags=re.S)
    m = re.search(r"\{.*\}", text, flags=re.S)
    if m:
        cands.append(m.group(0))
    for c in cands:
        try:
            obj = json.loads(c)
        except (ValueError, TypeError):
            continue
        if isinstance(obj, dict):
            num = next((obj[k] for k in ("skill", "skill_number", "number", "index", "choice", "selected_skill")
                        if k in obj), None)
            why = next((obj[k] for k in ("rationale", "reason", "reasoning", "explanation") if k in obj), "")
            if num is None:
                named = next((obj[k] for k in ("skill_name", "name", "selected_skill_name") if k in obj), None)
                if isinstance(named, str) and _name_index(named, names) is not None:
                    return _name_index(named, names), _three_sentences(why)
            if isinstance(num, str):
                if _name_index(num, names) is not None:
                    return _name_index(num, names), _three_sentences(why)
                mm = re.fullmatch(r"\s*(?:skill\s*|s)?#?\s*(\d+)\s*", num, flags=re.I)
                if mm is None and names and _names_in_text(num, names):
                    raise ValueError(f"skill {num!r} is not one of {names}")
                num = int(mm.group(1)) if mm else None
            if isinstance(num, (int, float)) and not isinstance(num, bool) and float(num).is_integer():
                n = int(num)
                if 1 <= n <= num_skills:
                    return n - 1, _three_sentences(why)
                raise ValueError(f"skill number {n} outside 1..{num_skills}")
        elif isinstance(obj, int) and not isinstance(obj, bool):
            if 1 <= obj <= num_skills:
                return obj - 1, ""
            raise ValueError(f"skill number {obj} outside 1..{num_skills}")
    m = re.search(r"\bskill\s*(?:number|no\.?|#)?\s*[:=]?\s*(\d+)\b", text, flags=re.I)
    rest = text
    if m is None:
        m = re.fullmatch(r"\(?(\d+)[).:]?(?:\s+(.*))?", text, flags=re.S)
        rest = (m.group(2) or "") if m else ""
    if m is not None:
        n = int(m.group(1))
        if 1 <= n <= num_skills:
            return n - 1, _three_sentences(rest)
        raise ValueError(f"skill number {n} outside 1..{num_skills}")
    hits = _names_in_text(text, names)
    if len(hits) == 1:
        return hits[0], _three_sentences(text)
    if len(hits) > 1:
        raise ValueError(f"the reply names several skills ({', '.join(names[i] for i in hits)})")
    raise ValueError("no skill number or name in the reply")


def _reply_text(resp: Any) -> str | None:
    """The message content of a chat completion; ValueError (one line) for a body that is not one."""
    if isinstance(resp, (str, bytes)):
        body = resp.decode("utf-8", "replace") if isinstance(resp, bytes) else resp
        head = " ".join(body.split())[:60]
        if head.lstrip().startswith("<"):
            raise ValueError(f"the server sent an HTML page, not a chat completion ({head!r}); is the base URL the "
                             "API root, e.g. http://host:port/v1?")
        raise ValueError(f"the server sent text that is not a chat completion ({head!r})" if head else
                         "the server sent an empty body")
    choices = getattr(resp, "choices", None)
    if not isinstance(choices, list):
        raise ValueError(f"the server's JSON is not a chat completion (no 'choices'; got {type(resp).__name__})")
    if not choices:
        return None
    msg = getattr(choices[0], "message", None)
    content = getattr(msg, "content", None)
    if content is not None and not isinstance(content, str):
        raise ValueError(f"the reply's message content is {type(content).__name__}, not text")
    return content


# ---------------------------------------------------------------- selector


class ReplyTooSlowOrLarge(ValueError):
    """A reply that did not arrive whole within the timeout, or was larger than max_reply_bytes."""


class VLMSelector:
    name = "vlm"

    def __init__(self, config: VLMConfig | None = None, client: Any = None, guard: bool = True) -> None:
        self.config = config or VLMConfig.from_env()
        self.config.validate()
        self._client = client
        self.guard = guard  # the preconditions guard (offline.guard_selection): on unless asked otherwise

    @property
    def client(self) -> Any:
        if self._client is None:
            self.config.check()
            from openai import OpenAI

            # transport retries are counted here, not by the SDK, so that one setting bounds them all
            self._client = OpenAI(base_url=self.config.base_url, api_key=self.config.api_key,
                                  timeout=self.config.timeout, max_retries=0)
        return self._client

    def _bounded_reply(self, client: Any, kwargs: dict[str, Any]) -> Any:
        """One request whose reply body is read in chunks against a deadline (config.timeout for the whole
        reply: the HTTP client's own timeout applies per read) and a size cap (config.max_reply_bytes). Returns
        the parsed chat completion (namespaces), or the body text when it is not JSON (_reply_text explains)."""
        import time
        from types import SimpleNamespace

        cfg = self.config
        deadline = time.monotonic() + float(cfg.timeout)
        chunks, size = [], 0
        with client.chat.completions.with_streaming_response.create(**kwargs) as raw:
            says_json = "json" in str(raw.headers.get("content-type", "")).lower()
            for chunk in raw.iter_bytes():
                chunks.append(chunk)
                size += len(chunk)
                if size > cfg.max_reply_bytes:
                    raise ReplyTooSlowOrLarge(f"the reply is larger than {cfg.max_reply_bytes} bytes (max_reply_bytes)")
                if time.monotonic() > deadline:
                    raise ReplyTooSlowOrLarge(f"no whole reply within {cfg.timeout:g} s (timeout)")
        body = b"".join(chunks).decode("utf-8", "replace")
        try:
            data = json.loads(body)
        except json.JSONDecodeError:
            if says_json:
                raise ValueError("the server's body is not JSON (an error page or a proxy?)") from None
            return body

        def ns(x: Any) -> Any:
            if isinstance(x, dict):
                return SimpleNamespace(**{k: ns(v) for k, v in x.items()})
            return [ns(v) for v in x] if isinstance(x, list) else x

        return ns(data) if isinstance(data, dict) else body

    def select(self, image: Any, instruction: str, skills: list[Skill] | SkillLibrary, scene: Any = None) -> Selection:
        import openai

        sk = skill_list(skills)
        instruction = check_instruction(instruction, allow_empty=True)
        sc = Scene.coerce(scene)
        messages = build_messages(instruction, sk, image_data_url(image), sc)
        cfg = self.config
        client = self.client
        kwargs: dict[str, Any] = {"model": cfg.model, "messages": messages, "temperature": cfg.temperature,
                                  "max_tokens": cfg.max_tokens}
        if cfg.json_mode:
            kwargs["response_format"] = {"type": "json_object"}
        problems: list[str] = []
        for attempt in range(cfg.max_retries + 1):
            try:
                text = _reply_text(self._bounded_reply(client, kwargs))
            except ValueError as e:  # JSONDecodeError (a body that is not JSON) or not a chat completion
                msg = str(e).splitlines()[0] if not isinstance(e, json.JSONDecodeError) else \
                    "the server's body is not JSON (an error page or a proxy?)"
                problems.append(f"attempt {attempt + 1}: {msg}")
                continue
            except openai.AuthenticationError:
                raise SelectorError(f"VLM server {cfg.base_url} rejected the API key") from None
            except openai.NotFoundError:
                raise SelectorError(f"VLM server {cfg.base_url}: model {cfg.model!r} or endpoint not found") from None
            except (openai.APIConnectionError, openai.APITimeoutError) as e:
                problems.append(f"attempt {attempt + 1}: cannot reach {cfg.base_url} ({type(e).__name__})")
                continue
            except openai.APIStatusError as e:
                problems.append(f"attempt {attempt + 1}: HTTP {e.status_code}")
                continue
            try:
                idx, why = parse_reply(text, len(sk), [s.name for s in sk])
            except ValueError as e:
                problems.append(f"attempt {attempt + 1}: {e}")
                continue
            sel = Selection(idx, sk[idx].name, why or f"The VLM chose skill {idx + 1}.", backend=self.name,
                            details={"attempts": attempt + 1, "reply": text, "model": cfg.model})
            return guard_selection(sel, sk, sc, instruction) if self.guard else sel
        raise SelectorError(f"VLM selection failed after {cfg.max_retries + 1} attempts: {problems[-1]}")
