"""Mutation tests: a wrong model must fail the validation checks.

Each perturbation of `particle.pm.perturb` (the test hook, identity by default, unreachable from a scene)
is applied alone; the validation checks are then run on models built under it: T1 at 800 particles
against its lattice-equivalent beam (tests/test_t1_elastic.py; the reference takes G_eff, span, I and
mass from the scene and the closed form, so the perturbation does not move it) and the two-particle
spectrum against its closed form (tests/test_lattice_closed_form.py). The test asserts that at least
one of them fails, and records which.
"""
import pytest
from test_lattice_closed_form import spectrum_error
from test_t1_elastic import lattice_beam_check, lattice_beam_errors, run_t1

from particle.pm.perturb import IDENTITY, PERTURBATION, perturbed

MUTATIONS = {
    "G x 2": {"shear_modulus": 2.0},
    "G x 1/2": {"shear_modulus": 0.5},
    "moment arm r0": {"moment_arm": 1.0},
    "n0 + 1 %": {"n0": 1.01},
    "mass + 1 %": {"mass": 1.01},
}


def failed_checks(mutation: dict) -> list[str]:
    """Names of the validation checks that fail on models built under `mutation`."""
    out = []
    with perturbed(**mutation):
        res = run_t1(800)
        dp, dT = lattice_beam_errors(res)
        print(f"T1 N=800 against the lattice-equivalent beam: peak {dp:+.4%}, period {dT:+.4%}")
        if not lattice_beam_check(res):
            out.append("T1 against the lattice-equivalent beam")
        err = spectrum_error()
        print(f"two-particle spectrum: largest frequency error {err:.3g}")
        if err >= 1e-9:
            out.append("two-particle spectrum")
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(MUTATIONS))
def test_a_mutation_fails_the_validation_checks(name):
    failed = failed_checks(MUTATIONS[name])
    print(f"{name}: fails {failed}")
    assert failed, f"the mutation '{name}' passes every validation check"
    assert PERTURBATION == IDENTITY


def test_the_hook_is_the_identity_by_default_and_refuses_unknown_names():
    assert PERTURBATION == IDENTITY
    with pytest.raises(KeyError, match="unknown perturbation"):
        with perturbed(young=2.0):
            pass
