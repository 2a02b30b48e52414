"""Issue 14, findings 5 and 6, the vehicle file: each hostile file that hung, ate memory or
printed a traceback is now one line naming the key (or the line) and exit 2."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adv_util import VEHICLE_TEXT, assert_clean, case, run_cli, run_falco
from falco_fsw import config
from falco_fsw.config import ConfigError


def _vehicle(tmp_path, text: str, name="v.yaml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _bomb(levels: int, fanout: int) -> str:
    """Anchors of anchors: `levels` lines of `fanout` aliases each expand to
    fanout**levels leaves; the value of a real key, whose error message used to print it."""
    lines = [f"  - &a0 [{', '.join(['lol'] * fanout)}]"]
    lines += [f"  - &a{i} [{', '.join([f'*a{i - 1}'] * fanout)}]" for i in range(1, levels)]
    return "vehicle:\n  name:\n" + "\n".join("  " + ln for ln in lines) + "\n"


@pytest.mark.parametrize("levels,fanout", [(9, 9), (4, 300)])
def test_alias_bomb_is_refused_at_once_with_a_short_message(tmp_path, levels, fanout):
    p = _vehicle(tmp_path, _bomb(levels, fanout))
    res = run_falco(["check-config", str(p)], label=f"alias bomb {p.stat().st_size} bytes")
    assert_clean(res.returncode, res.stdout, res.stderr, ok=(), what="alias bomb")
    assert "vehicle.name" in res.stderr and "alias" in res.stderr


def test_check_config_of_dev_zero_reads_a_bounded_amount():
    res = run_falco(["check-config", "/dev/zero"], label="check-config /dev/zero")
    assert_clean(res.returncode, res.stdout, res.stderr, ok=(), what="/dev/zero")
    assert "MiB" in res.stderr


def test_a_config_file_beyond_the_size_limit_is_refused(tmp_path):
    p = tmp_path / "big.yaml"
    with open(p, "w") as f:                 # valid YAML, all comment
        f.write(VEHICLE_TEXT)
        f.write(("# " + "x" * 1000 + "\n") * 3000)
    rc, out, err = run_cli(["check-config", str(p)], label="3 MB config")
    assert_clean(rc, out, err, ok=(), what="3 MB config")
    assert "at most" in err and "MiB" in err


def test_a_rejected_value_is_shown_shortened(tmp_path):
    p = _vehicle(tmp_path, VEHICLE_TEXT.replace("  name: FALCO-4\n", "  name: [" + "1, " * 100_000 + "1]\n", 1))
    rc, out, err = run_cli(["check-config", str(p)], label="100k-element value")
    assert_clean(rc, out, err, ok=(), what="long value")
    assert "vehicle.name" in err and len(err) < 600


@pytest.mark.parametrize("digits", [400, 5000])
@pytest.mark.parametrize("old,key", [("liftoff_mass_kg: 2.560", "vehicle.liftoff_mass_kg"),
                                     ("  bus: 1 ", "imu.bus"),
                                     ("landed_samples: 150", "flight.landed_samples")])
def test_a_huge_integer_names_the_key(digits, old, key):
    text = VEHICLE_TEXT.replace(old, old.split(":")[0] + ": " + "9" * digits + " ", 1)
    with pytest.raises(ConfigError) as info, case(f"{digits} digits at {key}"):
        config.load_text(text)
    assert str(info.value).startswith(f"<string>: {key}: ") and len(str(info.value)) < 600


def test_non_utf8_bytes_name_the_line(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes(VEHICLE_TEXT.encode().replace(b"FALCO-4\n", b"FALCO-4 \xe9t\xe9\n", 1))   # latin-1 bytes
    rc, out, err = run_cli(["check-config", str(p)], label="latin-1 config")
    assert_clean(rc, out, err, ok=(), what="latin-1")
    assert "UTF-8" in err and "line 8" in err


def test_deep_nesting_is_refused_naming_the_key(tmp_path):
    p = _vehicle(tmp_path, VEHICLE_TEXT.replace("  name: FALCO-4\n", "  name: " + "[" * 5000 + "]" * 5000 + "\n", 1))
    res = run_falco(["check-config", str(p)], label="5000 levels")
    assert_clean(res.returncode, res.stdout, res.stderr, ok=(), what="nesting")
    assert "vehicle.name" in res.stderr and "nesting" in res.stderr


def test_an_empty_inertia_row_names_the_row():
    text = VEHICLE_TEXT.replace("    - [0.0, 0.359686, 0.0]\n", "    - []\n", 1)
    with pytest.raises(ConfigError, match=r"vehicle\.inertia_kgm2\[1\]: got \[\], expected 3 numbers"), \
            case("empty inertia row"):
        config.load_text(text)


def test_an_ambient_pressure_that_unchokes_the_valves_is_refused(tmp_path):
    p = _vehicle(tmp_path, VEHICLE_TEXT.replace("ambient_pressure_pa: 101325.0", "ambient_pressure_pa: 400000", 1))
    for argv in (["check-config", str(p)], ["check", "--sim", "--config", str(p)]):
        rc, out, err = run_cli(argv, label=" ".join(argv[:2]) + " unchoked")
        assert_clean(rc, out, err, ok=(), what=argv[0])
        assert "rcs.gas.ambient_pressure_pa" in err and "choked" in err


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(gamma=st.floats(1.0, 2.0, exclude_min=True), p1=st.floats(1.0, 1e9), ratio=st.floats(0.0, 1.0,
                                                                                            exclude_min=True))
def test_the_loader_and_the_nozzle_model_agree_on_choked_flow(gamma, p1, ratio):
    """config.py repeats eq. (2) (it sits below gnc): what it accepts, choked_nozzle must take."""
    from falco_fsw.gnc.rcs import NozzleError, choked_nozzle
    text = (VEHICLE_TEXT.replace("gamma: 1.28", f"gamma: {gamma:.17e}", 1)       # 1.0e+00: YAML's float form
            .replace("regulated_pressure_pa: 6.0e+5", f"regulated_pressure_pa: {p1:.17e}", 1)
            .replace("ambient_pressure_pa: 101325.0", f"ambient_pressure_pa: {p1 * ratio:.17e}", 1))
    try:
        with case("choked flow"):
            cfg = config.load_text(text)
    except ConfigError as exc:
        assert exc.key_path == "rcs.gas.ambient_pressure_pa", str(exc)
        g = config.load_text(VEHICLE_TEXT).rcs.gas
        with pytest.raises(NozzleError, match="not choked"):
            choked_nozzle(float(f"{p1:.17e}"), g.regulated_temperature_k, float(f"{p1 * ratio:.17e}"),
                          float(f"{gamma:.17e}"), g.gas_constant_j_per_kgk, g.cd_area_m2)
        return
    g = cfg.rcs.gas
    choked_nozzle(g.regulated_pressure_pa, g.regulated_temperature_k, g.ambient_pressure_pa, g.gamma,
                  g.gas_constant_j_per_kgk, g.cd_area_m2)


@pytest.mark.parametrize("literal", ["1e-5", "5e-324", "6.0e5", "2E+3"])
def test_an_exponent_yaml_reads_as_text_gets_the_hint(literal):
    # found by the property above: YAML 1.1 wants a dot and a signed exponent
    text = VEHICLE_TEXT.replace("cd_area_m2: 9.737e-7", f"cd_area_m2: {literal}", 1)
    with pytest.raises(ConfigError, match=r"rcs\.gas\.cd_area_m2: .*write e\.g\. 6\.0e\+5 or 1\.0e-5"), \
            case(f"exponent {literal}"):
        config.load_text(text)
