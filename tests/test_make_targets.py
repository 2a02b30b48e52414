"""The Makefile a new user meets (issue 13): `make bench` leaves the tracked reference
run alone, and the first `make sim` says what its quiet pip is doing."""
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _dry(target: str, *extra: str) -> str:
    out = subprocess.run(["make", "-n", target, f"VENV=/nonexistent-venv-{target}", *extra], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    return out.stdout


def test_make_bench_writes_an_untracked_file_and_bench_reference_the_committed_one():
    bench = [ln for ln in _dry("bench").splitlines() if "benchmarks/run.py" in ln]
    assert bench and all("--out benchmarks/out/results.json" in ln for ln in bench)
    ref = [ln for ln in _dry("bench-reference").splitlines() if "benchmarks/run.py" in ln]
    assert ref and all("--out benchmarks/results.json" in ln for ln in ref)
    ignored = subprocess.run(["git", "check-ignore", "-q", "benchmarks/out/results.json"], cwd=ROOT)
    assert ignored.returncode == 0
    assert 'os.path.join(ROOT, "benchmarks", "out", "results.json")' in (ROOT / "benchmarks" / "run.py").read_text()


def test_first_make_sim_says_what_pip_is_doing():
    text = _dry("sim")
    assert "pip installs falco-fsw[plot]" in text and "about a minute the first time" in text
