"""The command line: messages one per line, exit codes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import tomli_w

from compare.cli import main

from tests.scene.helpers import base_scene

ROOT = Path(__file__).resolve().parents[2]


def _write(path: Path, d: dict) -> Path:
    path.write_bytes(tomli_w.dumps(d).encode())
    return path


def test_validate_reports_every_error_of_every_file(tmp_path, capsys):
    good = _write(tmp_path / "good.toml", base_scene())
    d = base_scene()
    d["camera"]["fov"] = 200.0
    d["lights"][0]["intensity"] = -3.0
    bad = _write(tmp_path / "bad.toml", d)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    code = main(["validate", str(good), str(bad), str(broken)])
    out = capsys.readouterr().out.splitlines()
    assert code == 2
    assert f"{bad}: camera.fov: 200 is out of range; expected (0, 180)" in out
    assert any(line.startswith(f"{bad}: lights[0].intensity: ") for line in out)
    assert any(line.startswith(f"{broken}: TOML syntax error") for line in out)
    assert not any(line.startswith(str(good)) for line in out)


def test_validate_valid_files_exit_zero(tmp_path):
    good = _write(tmp_path / "good.toml", base_scene())
    assert main(["validate", str(good)]) == 0


def test_module_entry_point_runs():
    r = subprocess.run([sys.executable, "-m", "compare", "validate", str(ROOT / "scenes")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def test_render_writes_an_exr(tmp_path, mi):
    d = base_scene()
    d["materials"]["shiny"]["k_specular"] = 0.0  # diffuse only: no plugin needed
    scene = _write(tmp_path / "s.toml", d)
    out = tmp_path / "out.exr"
    assert main(["render", str(scene), "--spp", "4", "--out", str(out)]) == 0
    bmp = mi.Bitmap(str(out))
    assert (bmp.width(), bmp.height()) == (32, 24)
