"""Material cards: shipped cards, round trip, one-line validation errors, derived values,
size-distribution sampling, and the `shearlab validate` command."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import typer
import yaml
from scipy.stats import truncnorm
from typer.testing import CliRunner

from shearlab.engine import ContactLaw
from shearlab.errors import InputError
from shearlab.material import Material, SizeDistribution, hertz_coefficient, read_card, schema_rows
from shearlab.material_cli import validate_command

ROOT = Path(__file__).parents[1]
MATERIALS = ROOT / "materials"
CARDS = ["copper-ore-5mc", "copper-ore-8mc", "copper-ore-dry"]
CARD_8MC = MATERIALS / "copper-ore-8mc.yaml"

# The seed's Table 1 (both moisture contents) and Table 2 / section 4.
TABLE1 = dict(poisson_ratio=0.34, youngs_modulus=119e9, density=2481.3, k1=4.75e8, k2=2.37e9,
              mu_s=0.35, mu_r=0.3, wall_friction=0.0, base_friction=0.7, radius_min=2.85e-3,
              radius_max=3.49e-3)
K_ADH = {"copper-ore-5mc": 3.56e8, "copper-ore-8mc": 5.93e8, "copper-ore-dry": 0.0}
TABLE2 = {"copper-ore-5mc": (47.3, 44.6, 54.8e3), "copper-ore-8mc": (46.7, 44.8, 38.7e3)}
# the seed's section 3.1: bulk density range of Sample 1 (kg/m^3)
LAB_BULK_DENSITY = {"copper-ore-5mc": (1042.8, 1752.4), "copper-ore-8mc": (1350.4, 1797.3)}


def card_dict(name: str = "copper-ore-8mc") -> dict:
    return read_card(MATERIALS / f"{name}.yaml")


@pytest.fixture(scope="module")
def cards() -> dict[str, Material]:
    return {name: Material.from_yaml(MATERIALS / f"{name}.yaml") for name in CARDS}


# ---- shipped cards -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CARDS)
def test_shipped_card_loads_and_matches_table_1(cards, name):
    material = cards[name]
    assert material.name == name
    assert material.law == "mepa" and material.n == 1.5
    assert material.density == pytest.approx(TABLE1["density"])
    assert material.youngs_modulus == pytest.approx(TABLE1["youngs_modulus"])
    assert material.poisson_ratio == pytest.approx(TABLE1["poisson_ratio"])
    assert material.size_distribution.bounds == pytest.approx((TABLE1["radius_min"], TABLE1["radius_max"]))
    assert material.size_distribution.radius_mean == pytest.approx(3.175e-3)

    law = material.contact_law()
    assert isinstance(law, ContactLaw)
    assert (law.normal, law.n, law.k1, law.k2, law.k_adh) == ("mepa", 1.5, TABLE1["k1"], TABLE1["k2"], K_ADH[name])
    assert (law.mu_s, law.mu_r) == (TABLE1["mu_s"], TABLE1["mu_r"])
    assert law.restitution == 0.5 and law.kappa_t == 1.0

    wall, base, lid = material.wall_law("wall"), material.wall_law("base"), material.wall_law("lid")
    assert wall.mu_s == TABLE1["wall_friction"] and base.mu_s == TABLE1["base_friction"] == lid.mu_s
    assert wall.k_adh == base.k_adh == 0.0  # no adhesion to walls unless the card says so
    assert (wall.k1, wall.k2, wall.n, wall.mu_r) == (law.k1, law.k2, law.n, law.mu_r)
    assert material.filling_contact_law().k_adh == K_ADH[name]  # default fraction 1.0


@pytest.mark.parametrize("name", ["copper-ore-5mc", "copper-ore-8mc"])
def test_plastic_limit_card_is_the_table_1_card_with_only_the_cap_added(cards, name):
    # the shipped capped card must not drift from Table 1 in anything but Luding's cap
    capped_dict, plain_dict = card_dict(f"{name}-plastic-limit"), card_dict(name)
    assert capped_dict["contact"].pop("plastic_limit_fraction") == 0.001
    assert capped_dict.pop("name") == f"{name}-plastic-limit"
    plain_dict.pop("name")
    assert capped_dict == plain_dict
    capped = Material.from_yaml(MATERIALS / f"{name}-plastic-limit.yaml")
    assert capped.plastic_limit == 0.001 and cards[name].plastic_limit == 0.0
    assert capped.k_adh == cards[name].k_adh


@pytest.mark.parametrize("name", ["copper-ore-5mc", "copper-ore-8mc"])
def test_cohesive_cards_carry_table_2(cards, name):
    reference = cards[name].reference
    jenike, dem, stress = TABLE2[name]
    assert reference.jenike_internal_friction_deg == jenike
    assert reference.dem_internal_friction_deg == dem
    assert reference.consolidation_stress_pa == pytest.approx(stress)
    assert reference.simulation_time_step_s == 1e-7
    assert (reference.bulk_density_min, reference.bulk_density_max) == LAB_BULK_DENSITY[name]
    assert cards["copper-ore-dry"].reference is None


def test_table_1_k_adh_is_a_percentage_of_k2(cards):
    # The docstring's observation: 15 % and 25 % of k2.
    assert cards["copper-ore-5mc"].k_adh / cards["copper-ore-5mc"].k2 == pytest.approx(0.15, abs=5e-4)
    assert cards["copper-ore-8mc"].k_adh / cards["copper-ore-8mc"].k2 == pytest.approx(0.25, abs=5e-4)


def test_yaml_exponent_floats_without_dot_or_sign_are_numbers(tmp_path):
    data = card_dict()
    text = yaml.safe_dump(data).replace("2370000000.0", "2.37e9")
    assert "2.37e9" in text
    path = tmp_path / "card.yaml"
    path.write_text(text)
    assert Material.from_yaml(path).k2 == 2.37e9


@pytest.mark.parametrize("name", CARDS)
def test_round_trip(tmp_path, cards, name):
    material = cards[name]
    card = material.to_dict()
    again = Material.from_dict(card, source="round trip")
    assert again == material
    assert again.to_dict() == card
    path = tmp_path / "card.yaml"
    path.write_text(yaml.safe_dump(card))
    assert Material.from_yaml(path) == material
    # the card dict carries the units in its keys
    assert card["particles"]["density_kg_m3"] == 2481.3
    assert card["particles"]["size_distribution"]["radius_min_mm"] == 2.85
    assert card["contact"]["k2_n_per_m_pow_n"] == 2.37e9


def test_round_trip_of_a_table_distribution_and_other_laws():
    data = card_dict()
    data["particles"]["size_distribution"] = {"kind": "table", "radius_mm": [2.9, 3.2, 3.5],
                                              "mass_fraction": [0.2, 0.5, 0.3]}
    material = Material.from_dict(data)
    assert Material.from_dict(material.to_dict()) == material
    for contact in ({"law": "hertz", "restitution": 0.5, "static_friction": 0.3, "rolling_friction": 0.1},
                    {"law": "linear", "kn_n_per_m": 1e6, "restitution": 0.5, "static_friction": 0.3,
                     "rolling_friction": 0.0}):
        data = card_dict()
        data["contact"] = contact
        del data["walls"]["adhesion_fraction"]
        material = Material.from_dict(data)
        assert material.contact_law().normal == contact["law"]
        assert Material.from_dict(material.to_dict()) == material
    assert material.contact_law().kn == 1e6 and material.wall_law("base").mu_s == 0.7


# ---- validation: one line naming file, field, value and the allowed range ---------------------------
def _set(path: str, value):
    def change(data):
        *parents, key = path.split(".")
        target = data
        for part in parents:
            target = target[part]
        target[key] = value
    return change


def _delete(path: str):
    def change(data):
        *parents, key = path.split(".")
        target = data
        for part in parents:
            target = target[part]
        del target[key]
    return change


def _rename(path: str, new_key: str):
    def change(data):
        *parents, key = path.split(".")
        target = data
        for part in parents:
            target = target[part]
        target[new_key] = target.pop(key)
    return change


SIZE = "particles.size_distribution"
BAD = [
    # id, change of the 8 % mc card (or raw text), fragments the message must contain
    ("unknown key with suggestion", _rename("contact.static_friction", "static_fricton"),
     ["contact.static_fricton = 0.35", "unknown key", "did you mean 'static_friction'", "allowed"]),
    ("wrong unit in the key", _rename(f"{SIZE}.radius_mean_mm", "radius_mean_m"),
     [f"{SIZE}.radius_mean_m = 3.175", "wrong unit 'm'", "radius_mean_mm in mm"]),
    ("wrong type", _set("particles.density_kg_m3", "2481.3 kg/m3"),
     ["particles.density_kg_m3 = '2481.3 kg/m3'", "wrong type (str)", "kg/m^3 is in the key name"]),
    ("negative density", _set("particles.density_kg_m3", -2481.3),
     ["particles.density_kg_m3 = -2481.3", "out of range", "10 < value <= 30000 kg/m^3"]),
    ("modulus in Pa under the GPa key", _set("particles.youngs_modulus_gpa", 119e9),
     ["particles.youngs_modulus_gpa = 1.19e+11", "out of range", "<= 2000 GPa"]),
    ("k2 below k1", _set("contact.k2_n_per_m_pow_n", 1e8),
     ["contact.k2_n_per_m_pow_n = 1e+08", "below k1", ">= contact.k1_n_per_m_pow_n = 4.75e+08"]),
    ("restitution above 1", _set("contact.restitution", 1.5),
     ["contact.restitution = 1.5", "out of range", "0 < value <= 1"]),
    ("restitution zero", _set("contact.restitution", 0),
     ["contact.restitution = 0", "out of range", "0 < value <= 1"]),
    ("n below 1", _set("contact.n", 0.5), ["contact.n = 0.5", "1 <= value <= 3"]),
    ("missing required field", _delete("walls.base_friction"),
     ["walls.base_friction = (missing)", "required key missing", "0 <= value <= 10"]),
    ("missing section", _delete("walls"), ["walls = (missing)", "required section missing"]),
    ("bounds not containing the mean", _set(f"{SIZE}.radius_min_mm", 3.2),
     [f"{SIZE}.radius_min_mm = 3.2", "above the mean radius", "<= radius_mean_mm = 3.175 mm"]),
    ("key of another law", _set("contact.kn_n_per_m", 1e6),
     ["contact.kn_n_per_m = 1e+06", "only for law linear"]),
    ("unknown friction load", _set("contact.friction_load", "seed"),
     ["contact.friction_load = 'seed'", "one of elastic, total, hysteretic"]),
    ("unknown law with suggestion", _set("contact.law", "mepaa"),
     ["contact.law = 'mepaa'", "did you mean 'mepa'", "one of mepa, hertz, linear"]),
    ("k2 not derivable for n = 1", lambda d: (_set("contact.n", 1.0)(d), _delete("contact.k2_n_per_m_pow_n")(d)),
     ["contact.k2_n_per_m_pow_n = (missing)", "cannot be derived for n = 1", "only when n = 1.5"]),
    ("boolean is not a number", _set("walls.wall_friction", True),
     ["walls.wall_friction = True", "wrong type (bool)"]),
    ("fractions do not sum to 1", _set(SIZE, {"kind": "table", "radius_mm": [3.0, 3.2], "number_fraction": [0.5, 0.6]}),
     [f"{SIZE}.number_fraction = [0.5, 0.6]", "sum to 1.1", "sum to 1"]),
    ("reference angle out of range", _set("reference.jenike_internal_friction_deg", 95),
     ["reference.jenike_internal_friction_deg = 95", "0 < value < 90 deg"]),
    ("lab bulk density range reversed", _set("reference.bulk_density_max_kg_m3", 1000.0),
     ["reference.bulk_density_max_kg_m3 = 1000", "below the minimum", ">= reference.bulk_density_min_kg_m3 = 1350.4"]),
    ("lab bulk density above the particle density", _set("reference.bulk_density_max_kg_m3", 2500.0),
     ["reference.bulk_density_max_kg_m3 = 2500", "at or above the particle density",
      "< particles.density_kg_m3 = 2481.3"]),
    ("section is not a mapping", _set("contact", [1, 2]), ["contact = [1, 2]", "not a mapping"]),
    ("bad YAML syntax", "name: x\nparticles: [1, 2\n", ["YAML syntax error", "line 3"]),
    ("duplicate key", "name: a\nname: b\n", ["(line 2) name = (repeated)", "duplicate key"]),
    ("empty file", "", ["(top level) = (empty)", "empty card"]),
    ("missing file", None, ["(file) = (missing)", "file not found"]),
]


def _write_bad_card(tmp_path: Path, change) -> Path:
    path = tmp_path / "bad-card.yaml"
    if change is None:
        return path
    if isinstance(change, str):
        path.write_text(change)
        return path
    data = card_dict()
    change(data)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("case, change, fragments", BAD, ids=[b[0] for b in BAD])
def test_bad_card_raises_one_line_naming_file_field_value(tmp_path, case, change, fragments):
    path = _write_bad_card(tmp_path, change)
    with pytest.raises(InputError) as caught:
        Material.from_yaml(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: "), message
    assert "allowed" in message, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def _cli() -> typer.Typer:
    app = typer.Typer()
    app.command("validate")(validate_command)

    @app.callback()
    def _root() -> None:  # a group, as in shearlab/cli.py
        pass

    return app


@pytest.mark.parametrize("case, change, fragments", BAD[::3] + BAD[-3:], ids=[b[0] for b in BAD[::3] + BAD[-3:]])
def test_cli_bad_card_exit_2_one_line_no_traceback(tmp_path, case, change, fragments):
    path = _write_bad_card(tmp_path, change)
    result = CliRunner().invoke(_cli(), ["validate", str(path)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {path}: ")
    assert fragments[0] in lines[0]
    assert "Traceback" not in result.stderr and result.stdout == ""


def test_cli_ok_and_explain():
    result = CliRunner().invoke(_cli(), ["validate", str(CARD_8MC)])
    assert result.exit_code == 0 and result.stdout.strip() == "OK: copper-ore-8mc"
    result = CliRunner().invoke(_cli(), ["validate", str(CARD_8MC), "--explain"])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert out.startswith("OK: copper-ore-8mc\n")
    for row in ("k2 (unloading/reloading)", "stable time step dt_limit", "Rayleigh time", "particles in the cell",
                "mean particle mass"):
        assert row in out
    units = {line.split("  ")[0]: line.split() for line in out.splitlines()[2:]}
    assert "N/m^1.5" in units["k2 (unloading/reloading)"]
    assert units["mean particle mass"][-1] == "kg"
    assert "s" in units["stable time step dt_limit"] and "kPa" in units["load for the time step"]
    assert "38.7" in units["load for the time step"]  # the card's consolidation stress
    # the lab's bulk density as solid fractions of the particle density: 1350.4 / 2481.3, 1797.3 / 2481.3
    lab = [line for line in out.splitlines() if line.startswith("laboratory bulk density")]
    assert len(lab) == 1 and "1350.4 .. 1797.3" in lab[0] and "solid fraction 0.544 .. 0.724" in lab[0]


def test_with_validates_and_names_the_field(cards):
    material = cards["copper-ore-8mc"]
    calibrated = material.with_(k_adh=4e8, mu_s=0.4)
    assert calibrated.contact_law().k_adh == 4e8 and calibrated.contact_law().mu_s == 0.4
    assert material.k_adh == 5.93e8  # the original is unchanged
    with pytest.raises(InputError, match=r"contact\.k2_n_per_m_pow_n = 1e\+08: below k1"):
        material.with_(k2=1e8)
    with pytest.raises(InputError, match=r"contact\.restitution = 0: out of range"):
        material.with_(restitution=0.0)
    with pytest.raises(InputError, match="did you mean 'k_adh'"):
        material.with_(kadh=1.0)


def test_programmatic_values_are_type_checked_and_material_pickles(cards):
    import pickle

    material = cards["copper-ore-5mc"]
    with pytest.raises(InputError, match=r"particles\.density_kg_m3 = '2481': wrong type \(str\)"):
        material.with_(density="2481")
    assert pickle.loads(pickle.dumps(material)) == material  # shear points run in other processes


def test_filling_and_wall_adhesion_fractions():
    data = card_dict()
    data["contact"]["filling_adhesion_fraction"] = 0.25
    data["walls"]["adhesion_fraction"] = 1.0
    data["walls"]["rolling_friction"] = 0.05
    material = Material.from_dict(data)
    assert material.filling_contact_law().k_adh == pytest.approx(0.25 * 5.93e8)
    assert material.contact_law().k_adh == 5.93e8
    assert material.wall_law("wall").k_adh == 5.93e8
    assert material.wall_law("base").mu_r == 0.05
    with pytest.raises(InputError, match="wall kind = 'roof'"):
        material.wall_law("roof")


def test_friction_load_reaches_particle_and_wall_laws():
    """``contact.friction_load`` (default Luding's ``elastic``; ``hysteretic`` the seed's
    eq. 6) is the particle law's and every wall law's, and the parameter row carries it."""
    from shearlab.engine.laws import FRICTION_LOAD, LOAD_ELASTIC, LOAD_HYSTERETIC
    assert Material.from_dict(card_dict()).contact_law().friction_load == "elastic"
    data = card_dict()
    data["contact"]["friction_load"] = "hysteretic"
    material = Material.from_dict(data)
    laws = [material.contact_law(), material.filling_contact_law(), material.wall_law("wall"),
            material.wall_law("base")]
    assert [law.friction_load for law in laws] == ["hysteretic"] * 4
    assert laws[0].row()[FRICTION_LOAD] == LOAD_HYSTERETIC
    assert Material.from_dict(card_dict()).contact_law().row()[FRICTION_LOAD] == LOAD_ELASTIC
    # written back only when chosen: older cards' dicts, hence their runs' checkpoint
    # identities, stay as they were
    assert Material.from_dict(material.to_dict()) == material
    assert "friction_load" not in Material.from_dict(card_dict()).to_dict()["contact"]
    # `validate --explain` names the rule in effect
    from shearlab.engine.laws import FRICTION_LOADS
    from shearlab.material import FRICTION_LOAD_RULES
    assert set(FRICTION_LOAD_RULES) == set(FRICTION_LOADS)
    row = [line for line in material.derived().table().splitlines() if line.startswith("friction load")]
    assert row and "hysteretic" in row[0] and "eq. 6" in row[0]


def test_plastic_limit_reaches_the_laws_and_scales_with_the_stiffness():
    """``contact.plastic_limit_fraction`` (Luding's φf; default 0, the seed's law) is the
    particle law's and the wall laws' ``plastic_limit``; left out of the dict at 0 (old
    runs' identities stay); the fidelity's stiffness scale s takes it to φf s^(-1/n)
    (tests/engine/test_laws.py checks that this keeps the capped pull-off force);
    ``--explain`` shows it; out of range names the key."""
    from shearlab.engine.laws import PLASTIC_LIMIT
    plain = Material.from_dict(card_dict())
    assert plain.contact_law().plastic_limit == 0.0 and plain.contact_law().row()[PLASTIC_LIMIT] == 0.0
    assert "plastic_limit_fraction" not in plain.to_dict()["contact"]
    data = card_dict()
    data["contact"]["plastic_limit_fraction"] = 0.02
    material = Material.from_dict(data)
    laws = [material.contact_law(), material.filling_contact_law(), material.wall_law("wall"),
            material.wall_law("base")]
    assert [law.plastic_limit for law in laws] == [0.02] * 4
    assert laws[0].row()[PLASTIC_LIMIT] == 0.02
    assert Material.from_dict(material.to_dict()) == material
    assert material.with_stiffness_scale(0.1).plastic_limit == pytest.approx(0.02 * 0.1 ** (-1 / 1.5))
    row = [line for line in material.derived().table().splitlines() if line.startswith("plastic limit")]
    assert row and "Luding" in row[0]
    data["contact"]["plastic_limit_fraction"] = 1.0
    with pytest.raises(InputError, match="contact.plastic_limit_fraction = 1"):
        Material.from_dict(data)



@pytest.mark.parametrize("scale", [1e-3, 0.1, 10.0])
def test_stiffness_scale_keeps_the_pull_off_force_of_a_preloaded_contact(scale):
    """The fidelity rule (no plastic limit, the seed's law): k1, k2 and k_adh all × s.
    A contact loaded to F on virgin loading and pulled apart then holds
    ``F k_adh (k2 - k1) / (k1 (k2 + k_adh))`` at most (seed eqs. 1-3), a ratio of the three
    stiffnesses, so the scaled card's contact pulls off at the same force."""
    from shearlab.engine import trace_contact

    material = Material.from_dict(card_dict())
    scaled = material.with_stiffness_scale(scale)
    for name in ("loading_stiffness", "unloading_stiffness", "k_adh"):
        assert getattr(scaled, name) == pytest.approx(scale * getattr(material, name), rel=1e-12)
    assert scaled.n == material.n and scaled.plastic_limit == 0.0
    preload = 2.0  # N
    k1, k2, k_adh = material.loading_stiffness, material.unloading_stiffness, material.k_adh
    expected = preload * k_adh * (k2 - k1) / (k1 * (k2 + k_adh))
    for card in (material, scaled):
        law = card.contact_law()
        d_max = (preload / law.k1) ** (1 / law.n)
        path = np.concatenate([np.linspace(0, d_max, 2000), np.linspace(d_max, 0, 20001)[1:]])
        pull_off = -trace_contact(law, overlaps=path).fn.min()
        assert pull_off == pytest.approx(expected, rel=1e-3)

# ---- derived values -----------------------------------------------------------------------------
def test_k2_and_k1_derived_from_e_nu_r_when_absent():
    data = card_dict()
    del data["contact"]["k2_n_per_m_pow_n"], data["contact"]["k1_n_per_m_pow_n"]
    material = Material.from_dict(data)
    r_mean = material.size_distribution.mean_radius()
    e_star = 119e9 / (2 * (1 - 0.34**2))
    expected = 4 / 3 * e_star * math.sqrt(r_mean / 2)
    assert material.k2 is None and material.k2_is_derived
    assert material.unloading_stiffness == pytest.approx(expected, rel=1e-12)
    assert material.loading_stiffness == pytest.approx(expected / 5, rel=1e-12)
    assert material.contact_law().k2 == pytest.approx(expected)
    assert "derived: 4/3 E* sqrt(R*)" in material.derived().table()
    assert Material.from_dict(material.to_dict()) == material  # stays derived
    # Table 1's k2 is 0.66 of that coefficient (../shared/DESIGN.md)
    assert 2.37e9 / hertz_coefficient(119e9, 0.34, 3.175e-3 / 2) == pytest.approx(0.66, abs=0.01)


def test_k1_above_a_derived_k2_names_k1():
    data = card_dict()
    del data["contact"]["k2_n_per_m_pow_n"]
    data["contact"]["k1_n_per_m_pow_n"] = 5e9
    with pytest.raises(InputError, match=r"contact\.k1_n_per_m_pow_n = 5e\+09: above k2; allowed <= k2 = 3\.5"):
        Material.from_dict(data, source="card.yaml")


def test_time_step_limit_against_a_hand_computation(cards):
    material = cards["copper-ore-5mc"]
    sigma = 54.8e3
    # hand: heaviest chain F = 5 σ d_max², overlap on virgin loading, unloading tangent stiffness
    f_chain = 5 * sigma * (2 * 3.49e-3) ** 2
    delta = (f_chain / 4.75e8) ** (1 / 1.5)
    k_max = max(1.5 * 2.37e9 * delta**0.5, 3.5 * 1.5 * 4.75e8 * delta**0.5)
    m_min = 2481.3 * 4 / 3 * math.pi * 2.85e-3**3
    dt_hand = 0.17 * math.sqrt(m_min / k_max)
    load_only = material.time_step(sigma, impact_speed_m_s=0.0)
    assert math.isfinite(load_only.dt_limit)
    assert load_only.dt_limit == pytest.approx(dt_hand, rel=1e-9)
    assert 5e-7 < dt_hand < 1.2e-6  # DESIGN.md: "a stable dt is ~5e-7 s"
    # with a filling impact the limit can only be smaller; by default the card's σ_pre is the load
    derived = material.derived()
    assert derived.load == pytest.approx(sigma) and derived.load_is_reference
    assert 0 < derived.time_step.dt_limit <= load_only.dt_limit
    assert derived.dt_default == pytest.approx(0.5 * derived.time_step.dt_limit)
    # a heavier load gives a smaller step (n = 3/2: the tangent stiffness grows with load)
    assert material.time_step(10 * sigma, 0.0).dt_limit < load_only.dt_limit
    # without a reference stress the stated default of 100 kPa is used
    assert cards["copper-ore-dry"].derived().load == 100e3


def test_rayleigh_time_by_hand(cards):
    material = cards["copper-ore-8mc"]
    g = 119e9 / (2 * 1.34)
    expected = math.pi * 2.85e-3 * math.sqrt(2481.3 / g) / (0.1631 * 0.34 + 0.8766)
    assert material.rayleigh_time() == pytest.approx(expected, rel=1e-12)


def test_particle_count_of_the_standard_cell(cards):
    material = cards["copper-ore-8mc"]
    cell_volume = math.pi * (0.100**2 - 0.050**2) * 0.040
    mean_sphere = 4 / 3 * math.pi * 3.175e-3**3
    count = material.particle_count()
    assert count == pytest.approx(0.58 * cell_volume / mean_sphere, rel=0.03)
    assert 3800 < count < 4300  # DESIGN.md: "about 4000 spheres"
    assert material.particle_count(0.05, 0.10, 0.020) == pytest.approx(count / 2, abs=1)
    assert material.particle_mass_mean() == pytest.approx(2481.3 * material.particle_volume_mean())
    assert material.particle_mass_mean() == pytest.approx(3.3e-4, rel=0.05)  # REFERENCES §3
    with pytest.raises(InputError):
        material.particle_count(0.1, 0.05)


# ---- size distribution ---------------------------------------------------------------------------
def test_truncated_gaussian_sampling_statistics(cards):
    material = cards["copper-ore-5mc"]
    radii = material.sample_radii(20000, np.random.default_rng(7))
    assert radii.shape == (20000,)
    assert radii.min() >= 2.85e-3 and radii.max() <= 3.49e-3
    sigma = 0.10 * 3.175e-3
    expected = truncnorm((2.85e-3 - 3.175e-3) / sigma, (3.49e-3 - 3.175e-3) / sigma, loc=3.175e-3, scale=sigma)
    standard_error = expected.std() / math.sqrt(radii.size)
    assert abs(radii.mean() - expected.mean()) < 4 * standard_error
    assert radii.std() == pytest.approx(expected.std(), rel=0.03)
    # truncated at ±1σ: the spread is about 54 % of σ, not σ itself
    assert radii.std() == pytest.approx(0.54 * sigma, rel=0.05)
    # the histogram fills the whole range (not, e.g., a constant radius)
    assert radii.min() < 2.87e-3 and radii.max() > 3.47e-3
    # E[r³] used for the mean volume agrees with the sample
    assert material.particle_volume_mean() == pytest.approx(np.mean(4 / 3 * np.pi * radii**3), rel=0.005)
    # reproducible with the same seed
    assert np.array_equal(material.sample_radii(10, 3), material.sample_radii(10, 3))


def test_default_bounds_from_the_spread_and_monodisperse():
    distribution = SizeDistribution("truncated_gaussian", radius_mean=3.175e-3, spread_fraction=0.1)
    assert distribution.bounds == pytest.approx((2.8575e-3, 3.4925e-3))
    assert distribution.std_fraction == 0.1
    equal = SizeDistribution("truncated_gaussian", radius_mean=3e-3, spread_fraction=0.0)
    assert np.all(equal.sample(5, 0) == 3e-3) and equal.radius_moment(3) == pytest.approx(27e-9)


def test_table_distribution_number_and_mass_fractions():
    by_number = SizeDistribution("table", radii=(1e-3, 2e-3), number_fractions=(0.25, 0.75))
    radii = by_number.sample(40000, 1)
    assert set(np.unique(radii)) == {1e-3, 2e-3}
    assert np.mean(radii == 1e-3) == pytest.approx(0.25, abs=0.01)
    # equal mass in both sizes: 8 times as many small spheres by number
    by_mass = SizeDistribution("table", radii=(1e-3, 2e-3), mass_fractions=(0.5, 0.5))
    assert np.mean(by_mass.sample(40000, 2) == 1e-3) == pytest.approx(8 / 9, abs=0.01)
    assert by_mass.mean_radius() == pytest.approx((8 * 1e-3 + 2e-3) / 9)


def test_schema_rows_document_every_key_with_unit_and_range():
    rows = schema_rows()
    keys = [row[0] for row in rows]
    assert len(keys) == len(set(keys))
    for key, unit, default, allowed, _ in rows:
        if "_mm" in key or "_kg_m3" in key or "_gpa" in key or "_kpa" in key or "_deg" in key:
            assert unit != "-", key
        assert allowed and default
    shipped = card_dict("copper-ore-5mc")
    flat = {f"{s}.{k}" for s, v in shipped.items() if isinstance(v, dict) for k in v if not isinstance(v[k], dict)}
    flat |= {f"{SIZE}.{k}" for k in shipped["particles"]["size_distribution"]}
    assert flat <= set(keys)


def test_validation_compiles_nothing():
    """`shearlab validate --explain` runs before any kernel is compiled or loaded."""
    code = (
        "import numba, sys, shearlab.engine as eng\n"
        "from shearlab.material import Material\n"
        f"Material.from_yaml({str(CARD_8MC)!r}).derived().table()\n"
        "used = [n for m in list(sys.modules.values()) if getattr(m, '__name__', '').startswith('shearlab')\n"
        "        for n, f in vars(m).items() if isinstance(f, numba.core.registry.CPUDispatcher) and f.signatures]\n"
        "print(len(used), used)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[0] == "0", result.stdout


@pytest.mark.parametrize("std_fraction", [0.10, 0.01])
def test_truncated_gaussian_radii_are_scipys_quantiles_of_the_same_uniforms(std_fraction):
    """The sampler inverts the distribution function with ndtr/ndtri (host-independent bits,
    material.py docstring); SciPy's truncnorm.ppf of the same uniform draws is the
    independent reference, also where σ is small against the bounds (α = -10)."""
    distribution = SizeDistribution("truncated_gaussian", radius_mean=3.175e-3, spread_fraction=0.1,
                                    std_fraction=std_fraction)
    radii = distribution.sample(5000, np.random.default_rng(11))
    sigma = std_fraction * 3.175e-3
    lo, hi = distribution.bounds
    u = np.random.default_rng(11).uniform(size=5000)  # the draws the sampler took
    expected = truncnorm((lo - 3.175e-3) / sigma, (hi - 3.175e-3) / sigma, loc=3.175e-3, scale=sigma).ppf(u)
    assert np.allclose(radii, expected, rtol=1e-12, atol=0.0)
    assert radii.min() >= lo and radii.max() <= hi
