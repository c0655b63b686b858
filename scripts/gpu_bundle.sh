#!/usr/bin/env bash
# Fetch, as wheels, what the GPU checks need beyond a CUDA image that already has torch, numpy, scipy,
# pandas, matplotlib, tensorboard, tqdm, pyyaml, h5py, imageio, lxml, requests, networkx, opencv,
# huggingface-hub, nvidia-ml-py, tabulate and pytest (the device image's list, /work/.library/device).
# Run here, where PyPI is reachable; the wheels go to .whl/ (git-ignored) and travel with the tree.
# Versions are those of this checkout's .venv, so the GPU machine runs what CI tests.
#   bash scripts/gpu_wheels.sh [PYTHON_VERSION=3.12] [DEST=.whl]
set -euo pipefail
PYV="${1:-3.12}"
OUT_DIR="${2:-.gpu}"
DEST="$OUT_DIR/wheels"
VENV_PY="${VENV_PY:-.venv/bin/python}"
# What the GPU path imports and the image lacks (mani_skill and sapien's own needs included; mani_skill
# imports IPython at import time, so IPython and its needs come too, less jedi, which IPython can do without).
NAMES=(torchrl tensordict hoptorch pyvers orjson importlib_metadata
       mani_skill sapien dacite defusedxml GitPython gitdb smmap gymnasium Farama-Notifications
       transforms3d trimesh tyro docstring_parser typeguard
       pytorch_kinematics arm_pytorch_utilities pytorch_seed importlib_resources pyperclip
       hydra-core omegaconf antlr4-python3-runtime
       ipython ipython_pygments_lexers decorator matplotlib-inline traitlets pexpect ptyprocess
       prompt_toolkit wcwidth stack_data executing asttokens pure_eval)
# mplib / toppra (mani_skill's motion planner) are left out: nothing the checks run imports them.
[ -x "$VENV_PY" ] || { echo "gpu_bundle: no $VENV_PY; run make setup first (versions are read from it)" >&2; exit 2; }
rm -rf "$DEST" && mkdir -p "$DEST"  # no wheels left from an earlier, interrupted run
PLAT=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64
      --platform manylinux2014_x86_64 --platform manylinux1_x86_64 --platform manylinux_2_24_x86_64
      --platform manylinux_2_31_x86_64 --platform manylinux_2_34_x86_64 --platform manylinux_2_35_x86_64)
for name in "${NAMES[@]}"; do
  ver=$("$VENV_PY" -m pip show "$name" 2>/dev/null | sed -n "s/^Version: //p" || true)
  spec="$name${ver:+==$ver}"
  if ! python3 -m pip download -q --no-deps --only-binary=:all: --python-version "$PYV" --implementation cp \
        "${PLAT[@]}" -d "$DEST" "$spec" 2>/dev/null; then
    # pure-Python packages published as sdists only: build the wheel here (no compiled code)
    python3 -m pip wheel -q --no-deps -w "$DEST" "$spec"
  fi
done
# The device tool carries at most 64 MiB with the tree: drop what the checks never read (other robots'
# meshes, HDR environment maps, sapien's C++ headers and stereo-sensor patterns). Checked by running
# the smoke training run on a venv holding only torch, the image's packages and these slim wheels.
python3 - "$DEST" <<'PY'
import sys, zipfile
from pathlib import Path

DROP = {
    "mani_skill": lambda n: (n.startswith("mani_skill/assets/robots/")
                             and n.split("/")[3] not in ("xarm7", "ability_hand"))
    or n.startswith("mani_skill/assets/environment_maps/") or n.endswith(".hdr")
    or n == "mani_skill/assets/maniskill2-scene-2.glb",
    "sapien": lambda n: n.startswith(("sapien/include/", "sapien/sensor/assets/patterns/")),
}
for whl in Path(sys.argv[1]).glob("*.whl"):
    drop = DROP.get(whl.name.split("-")[0])
    if drop is None:
        continue
    slim = whl.with_suffix(".slim")
    with zipfile.ZipFile(whl) as zin, zipfile.ZipFile(slim, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if drop(item.filename):
                continue
            data = zin.read(item)
            if item.filename.endswith(".dist-info/RECORD"):
                data = b"\n".join(l for l in data.split(b"\n") if not drop(l.split(b",")[0].decode())) + b"\n"
            zout.writestr(item, data)
    slim.replace(whl)
    print(f"slimmed {whl.name}: {whl.stat().st_size / 2**20:.1f} MiB")
PY
rm -rf "$OUT_DIR/site" && mkdir -p "$OUT_DIR/site"
for whl in "$DEST"/*.whl; do python3 -m zipfile -e "$whl" "$OUT_DIR/site"; done
tar -C "$OUT_DIR/site" -cf - . | xz -T0 -9 > "$OUT_DIR/site.tar.xz.tmp"
mv "$OUT_DIR/site.tar.xz.tmp" "$OUT_DIR/site.tar.xz"
rm -rf "$OUT_DIR/site" "$DEST"
echo "wrote $OUT_DIR/site.tar.xz ($(du -h "$OUT_DIR/site.tar.xz" | cut -f1)); carry it to the GPU machine and run scripts/gpu_check.sh"
