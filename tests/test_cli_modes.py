"""`jaxclunk modes`: table, JSON, turbine drag and bad arguments (in-process and as the
installed console script)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxclunk.model import presets
from jaxclunk.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def console_script():
    here = Path(sys.executable).parent / "jaxclunk"
    found = str(here) if here.exists() else shutil.which("jaxclunk")
    if found is None:
        pytest.fail("the 'jaxclunk' console script is not installed (pip install -e .)")
    return found


def test_table(capsys):
    code, out, err = run(capsys, "modes")
    assert code == 0
    assert err == ""
    shuffle = next(line for line in out.splitlines() if "driveline shuffle" in line)
    cols = shuffle.split()
    assert cols[0] == "1"
    assert cols[3] == "7.00"  # computed
    assert cols[4] == "6.54"  # published
    assert float(cols[-1]) == pytest.approx(0.60, abs=0.01)  # ζ [%]
    for desc in presets.MODE_DESCRIPTIONS:
        assert desc in out


def test_json(capsys):
    code, out, err = run(capsys, "modes", "--json")
    assert code == 0
    data = json.loads(out)
    f = data["frequencies_hz"]
    assert len(f) == 9 and all(isinstance(v, float) for v in f)
    assert all(a < b for a, b in zip(f, f[1:]))
    assert f[0] == pytest.approx(7.00, abs=0.05)
    np.testing.assert_allclose(f[1:], presets.PUBLISHED_FREQUENCIES_HZ[1:], rtol=0.01)
    assert len(data["damping_ratios"]) == 9
    np.testing.assert_allclose(data["damping_ratios"], presets.TARGET_DAMPING_RATIOS, atol=0.001)
    assert data["dof_names"] == list(presets.DOF_NAMES)
    assert len(data["dof_names"]) == 10
    shapes = np.asarray(data["mode_shapes"])
    assert shapes.shape == (9, 10)
    for shape in shapes:
        peak = np.argmax(np.abs(shape))
        assert shape[peak] == pytest.approx(1.0, abs=1e-12)
        assert np.max(np.abs(shape)) == pytest.approx(1.0, abs=1e-12)
    # shuffle: the vehicle barely moves against the drivetrain, which swings the most at
    # the turbine (largest rigid-body speed ratio): the turbine carries the peak
    assert data["dof_names"][int(np.argmax(np.abs(shapes[0])))] == "turbine"
    assert shapes[0][-1] < 0


def test_drag_changes_shuffle_damping(capsys):
    _, out0, _ = run(capsys, "modes", "--json")
    code, out2, _ = run(capsys, "modes", "--json", "--drag", "2")
    assert code == 0
    z0 = json.loads(out0)["damping_ratios"][0]
    z2 = json.loads(out2)["damping_ratios"][0]
    assert z0 == pytest.approx(0.006, abs=0.001)
    assert z2 > 0.05
    assert json.loads(out2)["turbine_drag"] == 2.0
    code, out, _ = run(capsys, "modes", "--drag", "2")
    assert code == 0
    assert "D = 2 N m s/rad" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["modes", "--drag", "-1"], "non-negative"),
        (["modes", "--drag", "abc"], "not a number"),
        (["modes", "--drag", "inf"], "finite"),
        (["modes", "--bogus"], "unrecognized arguments"),
        (["--bogus"], "unrecognized arguments"),
        (["frobnicate"], "invalid choice"),
        ([], "a command is required"),
        (["sweep", "--grid", "turbine_drag=1:2:2", "--solver", "rodas6"], "rodas5p"),
        (["simulate", "--solver", "rk4"], "kvaerno5"),
        (["sweep", "--grid", "turbine_drag=1:2:2", "--devices", "0"], "--devices must be at least 1"),
    ],
)
def test_bad_arguments(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert err.startswith("jaxclunk")
    assert needle in err


def test_console_script():
    exe = console_script()
    res = subprocess.run([exe, "modes"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "driveline shuffle" in res.stdout
    assert "7.00" in res.stdout
    assert "Traceback" not in res.stderr


def test_console_script_bad_argument():
    exe = console_script()
    res = subprocess.run([exe, "modes", "--drag", "-1"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stdout == ""
    assert len(res.stderr.strip().splitlines()) == 1
    assert "non-negative" in res.stderr
    assert "Traceback" not in res.stderr
