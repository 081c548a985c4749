"""The ``lsdiff-handling`` CLI and the plots (Figs. 1.6-1.18, 2.1-2.2, 3.2)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lsdiff_env import get_preset  # noqa: E402
from lsdiff_env.analysis import (  # noqa: E402
    handling_curve,
    handling_surface,
    handling_surfaces_uv,
)
from lsdiff_env.analysis.cli import main  # noqa: E402
from lsdiff_env.analysis.plots import (  # noqa: E402
    plot_handling_diagram,
    plot_handling_surface,
    plot_uv_surfaces,
    save_figure,
)

P = get_preset("compact")
PNG = b"\x89PNG"


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("surface", "curves", "uv", "coefficients"):
        assert cmd in out
    with pytest.raises(SystemExit):
        main(["curves", "--help"])
    assert "--manoeuvre" in capsys.readouterr().out


def test_coefficients(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["coefficients", "--preset", "compact", "--json", str(tmp_path / "c.json")]) == 0
    assert "K0 = 0.00333" in capsys.readouterr().out
    assert json.loads((tmp_path / "c.json").read_text())["F"] == pytest.approx(0.519, rel=0.02)


def test_surface_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, csv_path, js = tmp_path / "surface.png", tmp_path / "s.csv", tmp_path / "s.json"
    assert main(["surface", "--preset", "compact", "--n-ay", "8", "--n-s", "6", "--out",
                 str(out), "--csv", str(csv_path), "--json", str(js)]) == 0
    assert out.read_bytes()[:4] == PNG
    with csv_path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 48 and {"ay_m_s2", "s", "H_rad", "w_ay_s2_m", "w_s"} <= set(rows[0])
    data = json.loads(js.read_text())
    assert len(data["H"]) == 8 and len(data["H"][0]) == 6
    assert "8 x 6" in capsys.readouterr().out


def test_curves_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, csv_path = tmp_path / "curves.png", tmp_path / "c.csv"
    assert main(["curves", "--preset", "compact", "--manoeuvre", "speed", "--values",
                 "10,20,30,40", "--n", "10", "--out", str(out), "--csv", str(csv_path),
                 "--compare-linear"]) == 0
    assert out.read_bytes()[:4] == PNG
    with csv_path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 40 and {r["manoeuvre"] for r in rows} == {"speed"}
    assert "constant speed" in capsys.readouterr().out


def test_curves_steer_in_degrees(tmp_path: Path) -> None:
    js = tmp_path / "c.json"
    assert main(["curves", "--manoeuvre", "steer", "--values", "4", "--n", "5",
                 "--json", str(js)]) == 0
    assert json.loads(js.read_text())[0]["value"] == pytest.approx(math.radians(4.0))


def test_uv_command(tmp_path: Path) -> None:
    out = tmp_path / "uv.png"
    assert main(["uv", "--n-u", "5", "--n-delta", "5", "--diff", "open", "--out",
                 str(out), "--no-progress"]) == 0
    assert out.read_bytes()[:4] == PNG


def test_plots_write_pngs(tmp_path: Path) -> None:
    ay = np.linspace(0.5, 8.0, 12)
    curves = [handling_curve(P, "radius", r, ay) for r in (15.0, 40.0, 100.0)]
    lin = [handling_curve(P, "radius", r, ay, tyres="linear") for r in (15.0, 40.0, 100.0)]
    surf = handling_surface(P, np.linspace(0.5, 9.0, 10), np.linspace(0.01, 0.2, 8))
    uv = handling_surfaces_uv(P, np.linspace(10, 30, 6), np.radians(np.linspace(0.5, 4, 6)))
    for name, fig in (("diagram", plot_handling_diagram(curves, reference=lin)),
                      ("surface", plot_handling_surface(surf)),
                      ("uv", plot_uv_surfaces(uv))):
        path = save_figure(fig, tmp_path / "sub" / f"{name}.png")
        assert path.read_bytes()[:4] == PNG and path.stat().st_size > 10_000
