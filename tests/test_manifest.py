"""Test-set manifests: `gceval benchmark create`, `gceval run --benchmark` refusing a changed file by name, the
built-in manifest of the embedded samples, the leaderboard keeping runs on other manifests (or aligned) apart, and
`gcdata fetch` against a local HTTP server started here (a corrupt response refused and removed, an interrupted
download resumed by a Range request, a verified file never fetched again)."""
from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from gcdata.cli import main as gcdata_main
from gcdata.manifest import ManifestError, build_manifest, manifest_bytes, partial_path, read_manifest, verify
from gceval.cli import main as gceval_main


def test_builtin_samples_manifest_is_current(tmp_path):
    """What `gcdata samples` writes is exactly the built-in manifest's test set (so --benchmark samples holds)."""
    from gceval.benchmark import BUILTIN
    from gcdata.samples import write_samples

    write_samples(tmp_path / "s", seed=0)
    doc, _ = read_manifest(BUILTIN["samples"])
    verify(doc, tmp_path / "s")
    assert sorted(doc["assets"]) == ["skirt", "trousers", "tshirt", "tshirt_glb"]
    assert doc["protocol"]["name"] == "garmentcrafter-v1" and doc["licence"]["licence"] == "MIT"


def test_create_and_refuse_a_changed_file(tmp_path, capsys):
    from gcdata.samples import write_samples

    assets = tmp_path / "assets"
    write_samples(assets, names=["tshirt_glb", "trousers"])
    (assets / "LICENSE.txt").write_text("CC0\n")
    m = tmp_path / "set.json"
    assert gceval_main(["benchmark", "create", str(assets), "--name", "two", "--out", str(m), "--resolution", "64",
                        "--base-url", "http://example.org/two"]) == 0
    doc, sha = read_manifest(m)
    assert doc["assets"]["trousers"]["licence_files"] == ["LICENSE.txt"]
    assert doc["files"][0]["url"].startswith("http://example.org/two/")
    glb = assets / "tshirt_glb" / "tshirt.glb"
    data = bytearray(glb.read_bytes())
    data[100] ^= 1  # one byte of one file
    glb.write_bytes(bytes(data))
    (assets / "extra.obj").write_text("v 0 0 0\n")
    rc = gceval_main(["run", "--method", "mirror", "--benchmark", str(m), "--assets", str(assets), "--resolution",
                      "64", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and f"{glb}: changed (sha256 differs" in err and f"{assets / 'extra.obj'}: not in the manifest" \
        in err and "Traceback" not in err, err
    assert not (tmp_path / "r" / "ground_truth").exists()  # refused before anything was rendered
    # the protocol is the manifest's too
    glb.write_bytes(bytes(data[:100]) + bytes([data[100] ^ 1]) + bytes(data[101:]))
    (assets / "extra.obj").unlink()
    rc = gceval_main(["run", "--method", "mirror", "--benchmark", str(m), "--assets", str(assets), "--resolution",
                      "96", "--out", str(tmp_path / "r"), "--quiet"])
    assert rc == 2 and "resolution: run 96, manifest 64" in capsys.readouterr().err


def test_leaderboard_keeps_other_manifests_and_aligned_runs_apart():
    from gceval.leaderboard import Run, apart_reasons

    s = lambda sha, mode: {"benchmark": {"sha256": sha} if sha else None, "alignment": {"mode": mode}}
    runs = [Run("a", Path("a"), s("f" * 64, "none")), Run("b", Path("b"), s("f" * 64, "none")),
            Run("c", Path("c"), s("e" * 64, "none")), Run("d", Path("d"), s("f" * 64, "similarity")),
            Run("e", Path("e"), s(None, "none"))]
    why = apart_reasons(runs)
    assert set(why) == {"c", "d", "e"} and "aligned to the ground truth" in why["d"]
    assert "manifest eeeeeeeeeeee" in why["c"] and "without a manifest" in why["e"]


class _Server:
    """A local HTTP server for fetch: serves ``files`` with Range support; ``mode[path]`` = 'corrupt' (one byte
    flipped) or 'cut' (the first response ends after a third of the body)."""

    def __init__(self, files: dict[str, bytes]):
        self.files, self.mode, self.requests = files, {}, []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def do_GET(self):
                path = self.path.lstrip("/")
                outer.requests.append((path, self.headers.get("Range")))
                body = outer.files.get(path)
                if body is None:
                    self.send_error(404)
                    return
                if outer.mode.get(path) == "corrupt":
                    body = body[:10] + bytes([body[10] ^ 0xFF]) + body[11:]
                start = 0
                rng = self.headers.get("Range")
                if rng:
                    start = int(rng.split("=")[1].split("-")[0])
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
                else:
                    self.send_response(200)
                self.send_header("Content-Length", str(len(body) - start))
                self.end_headers()
                if outer.mode.get(path) == "cut":
                    outer.mode.pop(path)
                    self.wfile.write(body[start:start + len(body) // 3])
                    self.wfile.flush()
                    self.close_connection = True
                    return
                self.wfile.write(body[start:])

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def served(tmp_path):
    import numpy as np

    src = tmp_path / "src"
    (src / "a").mkdir(parents=True)
    rng = np.random.default_rng(0)
    (src / "a" / "big.bin").write_bytes(rng.integers(0, 256, 600_000, dtype=np.uint8).tobytes())
    (src / "a" / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    server = _Server({f: (src / f).read_bytes() for f in ("a/big.bin", "a/mesh.obj")})
    m = tmp_path / "m.json"
    m.write_bytes(manifest_bytes(build_manifest(src, "t", base_url=server.url)))
    yield server, m, src
    server.close()


def test_fetch_refuses_a_corrupt_response(served, tmp_path, capsys):
    server, m, src = served
    server.mode["a/big.bin"] = "corrupt"
    dest = tmp_path / "dest"
    assert gcdata_main(["fetch", str(m), str(dest)]) == 1
    out = capsys.readouterr().out
    assert "a/big.bin" in out and "wrong content (sha256" in out and "refused and removed" in out, out
    assert not (dest / "a" / "big.bin").exists() and not partial_path(dest / "a" / "big.bin").exists()
    assert (dest / "a" / "mesh.obj").read_bytes() == (src / "a" / "mesh.obj").read_bytes()
    server.files.pop("a/big.bin")
    assert gcdata_main(["fetch", str(m), str(dest)]) == 1
    assert "big.bin: HTTP 404" in capsys.readouterr().out and not (dest / "a" / "big.bin").exists()


def test_fetch_resumes_and_never_fetches_a_verified_file_again(served, tmp_path, capsys):
    server, m, src = served
    server.mode["a/big.bin"] = "cut"
    dest = tmp_path / "dest"
    assert gcdata_main(["fetch", str(m), str(dest)]) == 1
    out = capsys.readouterr().out
    assert "download interrupted after 200000 of 600000 bytes" in out and "run again to resume" in out, out
    final = dest / "a" / "big.bin"
    assert not final.exists() and partial_path(final).stat().st_size == 200_000
    assert gcdata_main(["fetch", str(m), str(dest)]) == 0
    assert ("a/big.bin", "bytes=200000-") in server.requests
    assert "1 fetched (1 resumed), 1 already there and verified" in capsys.readouterr().out
    assert final.read_bytes() == (src / "a" / "big.bin").read_bytes() and not partial_path(final).exists()
    verify(json.loads(m.read_text()), dest)
    n = len(server.requests)
    assert gcdata_main(["fetch", str(m), str(dest)]) == 0
    assert len(server.requests) == n and "0 fetched (0 resumed), 2 already there" in capsys.readouterr().out


def test_manifest_paths_cannot_leave_the_folder(tmp_path):
    bad = {"schema": "gcdata-manifest/1", "name": "x", "files": [{"path": "../x", "sha256": "0" * 64, "size": 1}]}
    (tmp_path / "m.json").write_text(json.dumps(bad))
    with pytest.raises(ManifestError, match=r"'\.\./x' is not a plain relative path"):
        read_manifest(tmp_path / "m.json")


def test_leaderboard_marks_aligned_runs_in_its_tables():
    import numpy as np

    from gceval.leaderboard import TABLES, Run, build_table

    def run(name, mode):
        vals = {t: {k: {"a": 1.0, "b": 2.0} for k, *_ in TABLES[t]} for t in TABLES}
        return Run(name, Path(name), {"alignment": {"mode": mode}, "assets": {"a": {}, "b": {}}}, vals)

    t = build_table([run("plain", "none"), run("plain2", "none"), run("al", "similarity")], "reconstruction",
                    np.random.default_rng(0), 100)
    rows = {r["run"]: r for r in t["rows"]}
    assert rows["al"]["aligned"] and "aligned to the ground truth" in rows["al"]["apart"]
    assert all("rank" not in m for m in rows["al"]["metrics"].values())
    assert rows["plain"]["metrics"]["psnr"]["rank"] in (1, 2)
    t = build_table([run("al", "similarity"), run("al2", "similarity")], "reconstruction", np.random.default_rng(0), 100)
    assert all(r["aligned"] and not r["apart"] for r in t["rows"])  # all aligned: ranked among themselves, marked
