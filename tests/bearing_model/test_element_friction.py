"""Friction laws: registry contract, derivatives, validation."""

from __future__ import annotations

import math

import pytest

from bearing_model import FRICTION_LAWS, BearingSpecError, make_friction, register_law
from bearing_model.friction import Coulomb, Mokha

EXAMPLES = {
    "coulomb": {"law": "coulomb", "mu": 0.05},
    "mokha": {"law": "mokha", "mu_max": 0.09, "mu_ratio": 0.5, "alpha": 20.0},
    "vel_dependent": {"law": "vel_dependent", "mu_slow": 0.04, "mu_fast": 0.09, "trans_rate": 30.0},
    "ptv": {"law": "ptv", "mu_ref": 0.06, "p_ref": 25e6, "rate": 100.0, "diffusivity": 1.44e-5,
            "conductivity": 18.0},
}


@pytest.fixture(params=sorted(FRICTION_LAWS))
def law(request):
    return make_friction(EXAMPLES[request.param])


def test_every_registered_law_has_an_example():
    assert set(EXAMPLES) == set(FRICTION_LAWS)


def test_contract_derivatives_match_finite_differences(law):
    for v in (0.0, 0.01, 0.05, 0.3, 1.0):
        mu, dv, dn = law.evaluate(v, 1e6)
        h = 1e-7
        fd_v = (law.evaluate(v + h, 1e6)[0] - law.evaluate(max(v - h, 0.0), 1e6)[0]) / (
            v + h - max(v - h, 0.0)
        )
        fd_n = (law.evaluate(v, 1e6 + 1.0)[0] - law.evaluate(v, 1e6 - 1.0)[0]) / 2.0
        assert mu >= 0
        assert math.isclose(dv, fd_v, rel_tol=1e-4, abs_tol=1e-9)
        assert math.isclose(dn, fd_n, abs_tol=1e-12)


def test_contract_round_trip(law):
    assert make_friction(law.to_dict()) == law
    assert law.mu_high == law.evaluate(1e6, 1.0)[0]


def test_mokha_limits_eq_2_37():
    m = Mokha(mu_max=0.092, mu_ratio=0.5, alpha=20.0)
    assert math.isclose(m.evaluate(0.0, 1.0)[0], 0.046)
    assert math.isclose(m.evaluate(10.0, 1.0)[0], 0.092, rel_tol=1e-12)
    assert math.isclose(m.evaluate(0.05, 1.0)[0], 0.092 * (1 - 0.5 * math.exp(-1.0)))
    assert Mokha(0.05, 1.0, 20.0).evaluate(0.0, 1.0)[0] == 0.05  # ratio 1 is Coulomb


@pytest.mark.parametrize(
    "d, field",
    [
        ({"law": "coulomb", "mu": -0.01}, "mu"),
        ({"law": "mokha", "mu_max": -0.1, "mu_ratio": 0.5, "alpha": 20}, "mu_max"),
        ({"law": "mokha", "mu_max": 0.1, "mu_ratio": 0.0, "alpha": 20}, "mu_ratio"),
        ({"law": "mokha", "mu_max": 0.1, "mu_ratio": 1.2, "alpha": 20}, "mu_ratio"),
        ({"law": "mokha", "mu_max": 0.1, "mu_ratio": 0.5, "alpha": -1}, "alpha"),
        ({"law": "mokha", "mu_max": 0.1, "mu_ratio": 0.5}, "alpha"),
        ({"law": "coulomb", "mu": 0.05, "speed": 3}, "speed"),
        ({"law": "stribeck", "mu": 0.05}, "law"),
        ({"law": "coulomb", "mu": "high"}, "mu"),
    ],
)
def test_bad_friction_names_the_field(d, field):
    with pytest.raises(BearingSpecError) as exc:
        make_friction(d, "rings[1].friction")
    assert exc.value.field == f"rings[1].friction.{field}"


def test_register_a_new_law():
    class PressureCoulomb(Coulomb):
        law = "pressure_coulomb"
        depends_on_normal = True

        def evaluate(self, speed, normal):
            return self.mu * (1 + 1e-8 * normal), self.mu * 1e-8 * 0, self.mu * 1e-8

    undo = register_law("pressure_coulomb", PressureCoulomb)
    try:
        law = make_friction({"law": "pressure_coulomb", "mu": 0.05})
        assert law.evaluate(0.0, 1e6)[0] == pytest.approx(0.05 * 1.01)
    finally:
        undo()
    assert "pressure_coulomb" not in FRICTION_LAWS
