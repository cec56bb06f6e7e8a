"""Start-up: `bogie-sim --help` and every command's parser load none of the heavy libraries.

The detector's and the simulator's libraries (MuJoCo, SciPy, scikit-image,
numba, matplotlib, Dask, trimesh) are imported by the commands that use
them, when they run; a fresh interpreter that only builds the parser must
not have them in ``sys.modules``.
"""

import subprocess
import sys

HEAVY = ("mujoco", "scipy", "skimage", "numba", "matplotlib", "dask", "distributed", "trimesh")


def test_building_the_parser_imports_no_heavy_library():
    script = ("import sys\nfrom bogie_sim.cli.main import build_parser\nbuild_parser()\n"
              f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_help_exits_0_lists_every_command_and_loads_not_even_numpy():
    # `bogie-sim --help` as main() runs it: not even NumPy, OpenCV or the detector package (export's
    # --format choices, which need pipeline.export, are built only when the command is `export`).
    light = HEAVY + ("numpy", "cv2", "pipeline", "pydantic")
    script = ("import sys\nfrom bogie_sim.cli.main import main\ntry:\n    main(['--help'])\n"
              "except SystemExit as done:\n    code = done.code\n"
              f"print(code, sorted(m for m in {light!r} if m in sys.modules), file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.stderr.strip().splitlines()[-1] == "0 []", out.stderr
    for command in ("render", "detect", "run", "reproduce", "sweep", "compare", "regress", "export", "bench"):
        assert command in out.stdout


def test_each_builtin_method_is_loaded_from_its_own_module_alone():
    # get_method imports only the module that registers the method asked for.
    script = ("import sys\nfrom pipeline.methods import _BUILTIN, get_method\n"
              "for name, module in _BUILTIN.items():\n"
              "    assert get_method(name).run.__module__ == 'pipeline.methods.' + module, name\n"
              "print('ok')")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
    lone = ("import sys\nfrom pipeline.methods import get_method\nget_method('robust')\n"
            "print(sorted(m for m in sys.modules if m.startswith('pipeline.methods.')))")
    out = subprocess.run([sys.executable, "-c", lone], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['pipeline.methods.robust']", out


def test_checking_a_method_name_loads_no_method():
    # `detect`, `run` and `reproduce` check a built-in --method by its name: no detector's libraries load
    # before the command runs it (`reproduce`'s parent process never runs one: the paper's numba is a second).
    script = ("import sys\nfrom bogie_sim.cli.main import _check_methods\n_check_methods(['robust', 'paper'])\n"
              "print(sorted(m for m in sys.modules if m.startswith('pipeline.methods.')), 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[] False", out
