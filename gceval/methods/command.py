"""``command --command 'CMD {input} {output} {asset}'``: a method that runs in its own environment (another venv's
Python, ``conda run``, ``docker run`` ...), so that a torch or diffusers model with its own pinned dependencies is
scored beside the pinned Mitsuba and Dr.Jit without sharing their process.

Per asset the toolkit writes ``work/input/`` (:func:`write_input_folder`)::

    input.png      the input view, RGBA (stored sRGB, straight alpha), as the protocol render holds it
    camera.json    its camera: intrinsics (fx, fy, cx, cy, width, height), K, fov_x_deg, c2w/w2c in OpenCV axes
                   (x right, y down, z forward) and c2w in OpenGL axes (x right, y up, z backward); the world is the
                   toolkit's normalised frame (Y up, front +Z); plus the asset id and the method seed
    targets.json   the protocol's target cameras (eval12: reconstruction, eval6: novel views), the same fields

then runs CMD, split like a shell line (``shlex``) with ``{input}``, ``{output}`` and ``{asset}`` replaced in each
word (no shell runs it: write ``bash -c '...'`` for pipes), in its own process group, with the environment of
``gceval`` less PYTHONPATH, PYTHONHOME and VIRTUAL_ENV (they belong to gceval's interpreter) plus
``--command-env KEY=VALUE`` entries. Its stdout and stderr go to ``work/command.log``. It must write the
``precomputed`` layout into ``{output}`` (points.ply and/or mesh.*, optionally nvs/); the outputs are read with the
same checks (:class:`gceval.methods.precomputed.OutputFolder`). A non-zero exit, a run past ``method_timeout_s``
(the whole process group is killed) or missing outputs fail that asset alone, naming the log and quoting its last
lines.
"""
from __future__ import annotations

import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from gcdata.camera import Camera, opencv_to_opengl
from gcdata.errors import ConfigError
from gcdata.imageio import ensure_dir, to_uint8, write_png
from gcdata.layout import write_json

from ..config import CommandOptions, MeshingOptions, MethodOptions
from . import Method, MethodInput, Reconstruction
from .precomputed import OutputFolder, _method_error

PLACEHOLDERS = ("{input}", "{output}", "{asset}")
DROPPED_ENV = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")
LOG_TAIL_LINES = 12


def camera_record(camera: Camera) -> dict:
    """A camera in both conventions, with its intrinsics (what a method from another code base needs)."""
    k = camera.intrinsics
    return {"intrinsics": k.to_dict(), "K": k.K.tolist(), "fov_x_deg": k.fov_x_deg,
            "c2w_opencv": camera.c2w.tolist(), "w2c_opencv": camera.w2c.tolist(),
            "c2w_opengl": opencv_to_opengl(camera.c2w).tolist()}


def write_input_folder(folder: Path, inp: MethodInput) -> None:
    """``input/`` of one asset: input.png, camera.json, targets.json (see the module docstring)."""
    ensure_dir(folder)
    write_png(folder / "input.png", to_uint8(inp.image))
    write_json(folder / "camera.json", {"asset": inp.asset_id, "seed": int(inp.seed),
                                        "world": "normalised: Y up, front +Z, bounding box centred at the origin "
                                                 "with largest extent 1",
                                        **camera_record(inp.camera)})
    targets = inp.targets or {}
    sets = inp.protocol_or_default().view_sets()
    write_json(folder / "targets.json", {
        **{table: {n: camera_record(targets[n]) for n in vs.names if n in targets} for table, vs in sets.items()},
        "nvs_files": f"write nvs/{sets['nvs'].trajectory}_NNN.png at these cameras, or nvs/cameras.json with views "
                     f"at your own"})


def log_tail(log: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = log.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return "(no log)"
    tail = [" ".join(t.split())[:200] for t in text[-lines:] if t.strip()]
    return " | ".join(tail) if tail else "(log empty)"


class Command(Method):
    """A command run per asset in its own environment (--command 'CMD {input} {output} {asset}')."""

    reads_outputs = True
    option_sections = (CommandOptions, MeshingOptions)  # meshing: for outputs that are points only

    def __init__(self, options: MethodOptions | None = None):
        super().__init__(options or MethodOptions())
        cmd = self.options.command
        if not cmd or not cmd.strip():
            raise ConfigError("method 'command' needs --command 'CMD {input} {output} {asset}' (key: options.command)")
        try:
            self.argv = shlex.split(cmd)
        except ValueError as e:
            raise ConfigError(f"key 'options.command': not a command line ({e})") from None
        if not any(ph in w for w in self.argv for ph in PLACEHOLDERS[:2]):
            raise ConfigError("key 'options.command': give {input} and/or {output}: the command reads the input "
                              "folder and writes its outputs into the output folder")
        self._outputs: dict[str, OutputFolder] = {}

    def describe(self) -> dict:
        return {"command": self.options.command, "command_env": list(self.options.command_env),
                "environment": "the subprocess's own (gceval's PYTHONPATH, PYTHONHOME and VIRTUAL_ENV removed)"}

    def environment(self) -> dict:
        env = {k: v for k, v in os.environ.items() if k not in DROPPED_ENV}
        for e in self.options.command_env:
            k, _, v = e.partition("=")
            env[k] = v
        return env

    def run_command(self, inp: MethodInput) -> tuple[OutputFolder, Reconstruction]:
        work = Path(inp.workdir)
        inp_dir, out_dir, log = work / "input", work / "output", work / "command.log"
        write_input_folder(inp_dir, inp)
        if out_dir.exists():  # outputs of an earlier, unfinished attempt
            import shutil

            shutil.rmtree(out_dir)
        ensure_dir(out_dir)
        subst = {"{input}": str(inp_dir.resolve()), "{output}": str(out_dir.resolve()), "{asset}": inp.asset_id}
        argv = []
        for w in self.argv:
            for ph, val in subst.items():
                w = w.replace(ph, val)
            argv.append(w)
        limit = inp.time_limit_s
        t0 = time.perf_counter()
        with open(log, "wb") as fh:
            try:
                proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT,
                                        env=self.environment(), cwd=str(work), start_new_session=True)
            except OSError as e:
                raise _method_error(f"command {argv[0]!r} cannot be started: {e.strerror or e}") from None
            try:
                rc = proc.wait(timeout=limit)
            except subprocess.TimeoutExpired:
                self._kill(proc)
                raise _method_error(f"command ran longer than {limit:g} s (key: method_timeout_s) and was killed; "
                                    f"log {log}: {log_tail(log)}") from None
            except BaseException as e:  # the evaluator's own time limit, an interrupt: never leave it running
                self._kill(proc)
                from ..evaluate import MethodError

                if isinstance(e, MethodError):
                    raise _method_error(f"{e}; the command was killed; log {log}: {log_tail(log)}") from None
                raise
        if rc != 0:
            raise _method_error(f"command exited with status {rc}; log {log}: {log_tail(log)}")
        out = OutputFolder(out_dir, out_dir, self.options.max_faces, inp.protocol_or_default().nvs.names)
        try:
            out.nvs_kind()
            rec = out.reconstruction()
        except Exception as e:
            raise _method_error(f"{e}; log {log}: {log_tail(log)}") from None
        rec.info = {**rec.info, "command_log": str(log.resolve()), "command_s": round(time.perf_counter() - t0, 3)}
        self._outputs[inp.asset_id] = out
        return out, rec

    @staticmethod
    def _kill(proc: subprocess.Popen) -> None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        proc.wait()

    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        return self.run_command(inp)[1]

    def can_synthesize(self, inp: MethodInput) -> bool:
        return self._outputs[inp.asset_id].nvs_kind() == "protocol"

    def own_views(self, inp: MethodInput):
        o = self._outputs[inp.asset_id]
        return o.own_views() if o.nvs_kind() == "own" else None

    def synthesize(self, inp: MethodInput, cameras) -> list[np.ndarray]:
        return self._outputs[inp.asset_id].protocol_views(cameras)
