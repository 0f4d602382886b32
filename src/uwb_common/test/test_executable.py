"""A console script signalled while it is still importing exits 0 without a traceback."""

import os
import subprocess
import sys
import textwrap

# Stands for an import a stop signal interrupts: plain Python code, a C extension whose
# initialisation turns an exception into "ImportError: initialization failed", and code that
# swallows one (importlib's module-lock callbacks: "Exception ignored").
SLOW_MODULES = {
    "python_code": """
        import os, signal, time
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
    """,
    "c_extension_init": """
        import os, signal, time
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except BaseException as stop:
            raise ImportError("initialization failed") from stop
    """,
    "swallowed_in_a_callback": """
        import os, signal, time
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except BaseException:
            pass
    """,
}
BROKEN_MODULE = 'raise ImportError("no module named numpy")'
MAIN = "\ndef main():\n    print('main ran')\n"


def _run_program(tmp_path, module_source: str) -> subprocess.CompletedProcess:
    (tmp_path / "slow_module.py").write_text(textwrap.dedent(module_source) + MAIN)
    launcher = "from uwb_common.executable import Program\nraise SystemExit(Program('slow_module:main')())"
    return subprocess.run([sys.executable, "-c", launcher], cwd=tmp_path, capture_output=True,
                          text=True, timeout=30, env=_env_with(tmp_path))


def _env_with(path) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), os.environ.get("PYTHONPATH", "")])}


def test_a_stop_while_importing_exits_0_without_a_traceback(tmp_path):
    for name, source in SLOW_MODULES.items():
        result = _run_program(tmp_path, source)
        assert (result.returncode, result.stdout, result.stderr) == (0, "", ""), name


def test_an_import_failing_without_a_stop_still_fails_with_its_traceback(tmp_path):
    result = _run_program(tmp_path, BROKEN_MODULE)
    assert result.returncode == 1 and "no module named numpy" in result.stderr


def test_a_program_that_imports_runs_its_main(tmp_path):
    result = _run_program(tmp_path, "")
    assert (result.returncode, result.stdout.strip()) == (0, "main ran")
