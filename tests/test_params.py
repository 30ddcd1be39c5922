"""Validation, sizes, type counts, hashing and presets of :mod:`minlqg_env.params`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from minlqg_env.params import PRESETS, AgentType, MinLQGParams, preset

SCALAR = dict(A=0.1, B=0.2, sigma=1.5, Q=0.1, R=5.0, M=500.0)
PLANAR = dict(A=np.zeros((2, 2)), B=np.eye(2), sigma=np.eye(2), Q=1.0, R=1.0, M=50.0)


def scalar_type(**changes) -> AgentType:
    return AgentType(**{**SCALAR, **changes})


def planar_type(**changes) -> AgentType:
    return AgentType(**{**PLANAR, **changes})


# ------------------------------------------------------------------------ AgentType
class TestAgentTypeValidation:
    def test_scalars_become_matrices(self):
        t = scalar_type()
        assert (t.n, t.m) == (1, 1)
        for name in ("A", "B", "sigma", "Q", "R", "M"):
            assert getattr(t, name).shape == (1, 1)
        assert t.M[0, 0] == 500.0

    def test_scalar_means_multiple_of_identity(self):
        t = planar_type(Q=0.5)
        np.testing.assert_array_equal(t.Q, 0.5 * np.eye(2))
        np.testing.assert_array_equal(t.sigma, np.eye(2))

    def test_rectangular_B_sets_m(self):
        t = planar_type(B=np.array([[1.0], [0.5]]), R=2.0)
        assert (t.n, t.m) == (2, 1)
        assert t.R.shape == (1, 1)

    def test_arrays_are_read_only_and_frozen(self):
        t = scalar_type()
        with pytest.raises(ValueError, match="read-only"):
            t.A[0, 0] = 1.0
        with pytest.raises(dataclasses.FrozenInstanceError):
            t.A = np.eye(1)

    def test_inputs_are_copied(self):
        Q = np.eye(2)
        t = planar_type(Q=Q)
        Q[0, 0] = 7.0
        assert t.Q[0, 0] == 1.0

    @pytest.mark.parametrize(
        ("changes", "message"),
        [
            (dict(A=np.zeros((2, 3))), r"A must be a scalar or a square n x n matrix, got shape \(2, 3\)"),
            (dict(A=np.zeros((2, 2, 2))), "A must be a scalar or a square"),
            (dict(B=np.ones((3, 1))), r"B must be a scalar or an n x m matrix with n = 2, got shape \(3, 1"),
            (dict(sigma=np.eye(3)), r"sigma must be a scalar or a 2x2 matrix, got shape \(3, 3\)"),
            (dict(Q=np.eye(3)), r"Q must be a scalar or a 2x2 matrix, got shape \(3, 3\)"),
            (dict(R=np.eye(3)), r"R must be a scalar or a 2x2 matrix, got shape \(3, 3\)"),
            (dict(M=np.ones(2)), r"M must be a scalar or a 2x2 matrix, got shape \(2,\)"),
        ],
    )
    def test_inconsistent_shapes(self, changes, message):
        with pytest.raises(ValueError, match=message):
            planar_type(**changes)

    def test_Q_not_symmetric(self):
        with pytest.raises(ValueError, match="Q must be symmetric"):
            planar_type(Q=np.array([[1.0, 0.5], [0.0, 1.0]]))

    def test_Q_not_psd(self):
        msg = "Q must be symmetric positive semi-definite; its smallest eigenvalue is -1"
        with pytest.raises(ValueError, match=msg):
            planar_type(Q=np.diag([1.0, -1.0]))

    def test_Q_zero_is_allowed(self):
        assert np.all(planar_type(Q=0.0).Q == 0.0)

    @pytest.mark.parametrize("name", ["R", "M"])
    def test_R_M_not_symmetric(self, name):
        with pytest.raises(ValueError, match=f"{name} must be symmetric"):
            planar_type(**{name: np.array([[2.0, 1.0], [0.0, 2.0]])})

    @pytest.mark.parametrize("name", ["R", "M"])
    @pytest.mark.parametrize("value", [0.0, -1.0, np.diag([1.0, 0.0])])
    def test_R_M_not_positive_definite(self, name, value):
        msg = f"{name} must be symmetric positive definite; its smallest eigenvalue"
        with pytest.raises(ValueError, match=msg):
            planar_type(**{name: value})

    @pytest.mark.parametrize("sigma", [0.0, np.array([[1.0, 2.0], [0.5, 1.0]])])
    def test_sigma_singular(self, sigma):
        with pytest.raises(ValueError, match="sigma must be invertible"):
            planar_type(sigma=sigma)

    def test_sigma_need_not_be_symmetric(self):
        sigma = np.array([[1.0, 0.3], [0.0, 2.0]])
        np.testing.assert_array_equal(planar_type(sigma=sigma).sigma, sigma)

    @pytest.mark.parametrize("name", ["A", "B", "sigma", "Q", "R", "M"])
    @pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
    def test_non_finite(self, name, bad):
        with pytest.raises(ValueError, match=f"{name} must be finite"):
            scalar_type(**{name: bad})

    def test_non_numeric(self):
        with pytest.raises(ValueError, match="A must be a finite real number or array, got 'abc'"):
            scalar_type(A="abc")


class TestAssumption1:
    def test_scalar_eta_closed_form(self):
        # n = m = 1: B R^-1 B' = eta sigma^2 with eta = B^2 / (R sigma^2).
        t = scalar_type()
        assert t.assumption1_eta() == pytest.approx(0.2**2 / (5.0 * 1.5**2), rel=1e-14)

    def test_planar_identity_eta_is_one(self):
        assert planar_type().assumption1_eta() == pytest.approx(1.0, rel=1e-14)

    def test_matrix_case_that_holds(self):
        # B = 2 sigma, R = 4 I  ->  B R^-1 B' = sigma sigma', eta = 1.
        sigma = np.array([[1.0, 0.3], [0.0, 2.0]])
        t = planar_type(sigma=sigma, B=2.0 * sigma, R=4.0)
        assert t.assumption1_eta() == pytest.approx(1.0, rel=1e-12)

    def test_fails_when_not_proportional(self):
        t = planar_type(B=np.diag([1.0, 2.0]))
        assert t.assumption1_eta() is None

    def test_fails_for_rank_deficient_B(self):
        t = planar_type(B=np.array([[1.0], [0.0]]), R=1.0)
        assert t.assumption1_eta() is None

    def test_zero_B(self):
        assert scalar_type(B=0.0).assumption1_eta() is None

    def test_params_collects_etas(self):
        etas = preset("hetero-2").assumption1_etas()
        assert etas == pytest.approx((0.04 / (5 * 2.25), 0.04 / (5 * 4.0)))


def test_BRinvBt():
    B = np.array([[1.0], [2.0]])
    t = planar_type(B=B, R=4.0)
    np.testing.assert_allclose(t.BRinvBt, B @ B.T / 4.0)


# ----------------------------------------------------------------------- MinLQGParams
def params(**changes) -> MinLQGParams:
    base = dict(types=(scalar_type(),), destinations=[-10.0, 10.0], horizon=2.0, initial_mean=0.3, initial_cov=1.0)
    return MinLQGParams(**{**base, **changes})


class TestParamsValidation:
    def test_single_type_accepted(self):
        p = MinLQGParams(types=scalar_type(), destinations=[1.0])
        assert p.types == (scalar_type(),)
        assert p.fractions == (1.0,)

    def test_default_fractions_are_equal(self):
        p = params(types=(scalar_type(), scalar_type(Q=1.0), scalar_type(Q=2.0)))
        assert p.fractions == pytest.approx((1 / 3, 1 / 3, 1 / 3))

    def test_sizes(self):
        p = preset("planar-3")
        assert (p.n, p.m, p.k, p.l) == (2, 2, 1, 3)
        assert p.destinations.shape == (3, 2)
        assert p.initial_mean.shape == (2,)
        assert p.initial_cov.shape == (2, 2)

    def test_no_types(self):
        msg = "types must be one AgentType or a non-empty sequence of AgentType"
        with pytest.raises(ValueError, match=msg):
            params(types=())

    def test_not_agent_types(self):
        with pytest.raises(ValueError, match="types must be one AgentType"):
            params(types=("nope",))

    def test_types_must_share_dimensions(self):
        with pytest.raises(
            ValueError,
            match=r"all types must share state and control dimensions; type 0 has "
            r"\(n, m\) = \(1, 1\) but type 1 has \(2, 2\)",
        ):
            params(types=(scalar_type(), planar_type()))

    def test_fraction_count(self):
        msg = r"fractions must have one entry per type \(k = 1\), got \[0.5, 0.5\]"
        with pytest.raises(ValueError, match=msg):
            params(fractions=(0.5, 0.5))

    def test_fractions_negative(self):
        with pytest.raises(ValueError, match=r"fractions must be non-negative, got \[1.5, -0.5\]"):
            params(types=(scalar_type(), scalar_type(Q=1.0)), fractions=(1.5, -0.5))

    def test_fractions_must_sum_to_one(self):
        with pytest.raises(ValueError, match="fractions must sum to 1, got sum 0.9"):
            params(types=(scalar_type(), scalar_type(Q=1.0)), fractions=(0.5, 0.4))

    def test_fractions_non_finite(self):
        with pytest.raises(ValueError, match="fractions must be finite"):
            params(fractions=(np.nan,))

    @pytest.mark.parametrize("destinations", [[], np.zeros((0, 1))])
    def test_no_destination(self, destinations):
        with pytest.raises(ValueError, match=r"there must be at least one destination \(l >= 1\)"):
            params(destinations=destinations)

    def test_destinations_wrong_dimension(self):
        msg = r"destinations must be an \(l, n\) array with n = 1, got shape \(2, 2\)"
        with pytest.raises(ValueError, match=msg):
            params(destinations=np.zeros((2, 2)))

    def test_destinations_non_finite(self):
        with pytest.raises(ValueError, match="destinations must be finite"):
            params(destinations=[0.0, np.inf])

    def test_destinations_must_be_distinct(self):
        with pytest.raises(ValueError, match="destinations must be distinct points"):
            params(destinations=[1.0, 1.0])

    def test_flat_destinations_for_n1(self):
        assert params(destinations=[-1.0, 0.0, 4.0]).destinations.shape == (3, 1)

    def test_single_planar_destination_row(self):
        p = MinLQGParams(types=planar_type(), destinations=[1.0, 2.0], initial_mean=0.0, initial_cov=1.0)
        assert p.destinations.shape == (1, 2)

    @pytest.mark.parametrize("horizon", [0.0, -1.0, [1.0, 2.0]])
    def test_non_positive_horizon(self, horizon):
        with pytest.raises(ValueError, match="horizon must be a positive finite real number"):
            params(horizon=horizon)

    @pytest.mark.parametrize("horizon", [np.nan, np.inf])
    def test_horizon_non_finite(self, horizon):
        with pytest.raises(ValueError, match="horizon must be a positive finite real number"):
            params(horizon=horizon)

    def test_initial_mean_shape(self):
        msg = r"initial_mean must be a scalar or a vector of length n = 1, got shape \(2,\)"
        with pytest.raises(ValueError, match=msg):
            params(initial_mean=[0.0, 1.0])

    def test_initial_mean_non_finite(self):
        with pytest.raises(ValueError, match="initial_mean must be finite"):
            params(initial_mean=np.nan)

    def test_initial_cov_not_psd(self):
        with pytest.raises(ValueError, match="initial_cov must be symmetric positive semi-definite"):
            params(initial_cov=-1.0)

    def test_initial_cov_not_symmetric(self):
        with pytest.raises(ValueError, match="initial_cov must be symmetric"):
            MinLQGParams(
                types=planar_type(),
                destinations=[[0.0, 0.0]],
                initial_mean=0.0,
                initial_cov=np.array([[1.0, 0.2], [0.0, 1.0]]),
            )

    def test_initial_cov_shape(self):
        msg = r"initial_cov must be a scalar or a 1x1 matrix, got shape \(2, 2\)"
        with pytest.raises(ValueError, match=msg):
            params(initial_cov=np.eye(2))

    def test_initial_cov_zero_is_allowed(self):
        # A deterministic start is a valid (degenerate) Gaussian law.
        assert params(initial_cov=0.0).initial_cov[0, 0] == 0.0

    def test_initial_cov_non_finite(self):
        with pytest.raises(ValueError, match="initial_cov must be finite"):
            params(initial_cov=np.inf)

    def test_replace_revalidates(self):
        p = params()
        assert p.replace(horizon=3.0).horizon == 3.0
        with pytest.raises(ValueError, match="horizon must be a positive finite real number"):
            p.replace(horizon=-3.0)

    def test_frozen(self):
        p = params()
        with pytest.raises(dataclasses.FrozenInstanceError):
            p.horizon = 1.0
        with pytest.raises(ValueError, match="read-only"):
            p.destinations[0, 0] = 0.0


class TestTypeCounts:
    @pytest.mark.parametrize("n_agents", [1, 2, 3, 7, 10, 99, 100, 1001])
    @pytest.mark.parametrize("fractions", [(1.0,), (0.6, 0.4), (0.5, 0.3, 0.2), (1 / 3, 1 / 3, 1 / 3), (0.0, 1.0)])
    def test_sum_and_proportionality(self, n_agents, fractions):
        types = tuple(scalar_type(Q=float(s)) for s in range(len(fractions)))
        counts = params(types=types, fractions=fractions).type_counts(n_agents)
        assert counts.sum() == n_agents
        assert np.all(counts >= 0)
        assert np.all(np.abs(counts - np.asarray(fractions) * n_agents) < 1.0)

    def test_largest_remainder(self):
        types = (scalar_type(), scalar_type(Q=1.0), scalar_type(Q=2.0))
        p = params(types=types, fractions=(0.45, 0.35, 0.2))
        # 10 agents: exact 4.5, 3.5, 2.0 -> floors 4, 3, 2 and one left over; ties go to the first type.
        np.testing.assert_array_equal(p.type_counts(10), [5, 3, 2])
        # 3 agents: exact 1.35, 1.05, 0.6 -> floors 1, 1, 0; the largest remainder (0.6) gets it.
        np.testing.assert_array_equal(p.type_counts(3), [1, 1, 1])

    def test_hetero_preset(self):
        np.testing.assert_array_equal(preset("hetero-2").type_counts(100), [60, 40])
        np.testing.assert_array_equal(preset("hetero-2").type_counts(7), [4, 3])

    @pytest.mark.parametrize("n_agents", [0, -3, 2.5, 10.0, True, "10", None])
    def test_invalid(self, n_agents):
        with pytest.raises(ValueError, match=f"n_agents must be a positive integer, got {n_agents!r}"):
            params().type_counts(n_agents)

    def test_numpy_integers(self):
        np.testing.assert_array_equal(preset("hetero-2").type_counts(np.int64(10)), [6, 4])


class TestHashing:
    def test_equal_objects_hash_equal(self):
        a, b = params(), params()
        assert a is not b
        assert a == b and hash(a) == hash(b)
        assert {a: 1}[b] == 1
        assert scalar_type() == scalar_type() and hash(scalar_type()) == hash(scalar_type())

    def test_scalar_and_matrix_spellings_are_equal(self):
        assert planar_type(Q=2.0) == planar_type(Q=2.0 * np.eye(2))

    @pytest.mark.parametrize(
        "changes",
        [
            dict(horizon=3.0),
            dict(destinations=[-10.0, 11.0]),
            dict(initial_mean=0.0),
            dict(initial_cov=2.0),
            dict(types=(scalar_type(Q=0.2),)),
        ],
    )
    def test_any_change_makes_unequal(self, changes):
        assert params(**changes) != params()

    def test_fractions_matter(self):
        types = (scalar_type(), scalar_type(Q=1.0))
        assert params(types=types, fractions=(0.5, 0.5)) != params(types=types, fractions=(0.6, 0.4))

    def test_not_equal_to_other_objects(self):
        assert params() != "params"
        assert scalar_type() != 1.0


class TestPresets:
    @pytest.mark.parametrize("name", sorted(PRESETS))
    def test_all_presets_build_and_are_stable(self, name):
        p = preset(name)
        assert isinstance(p, MinLQGParams)
        assert p == PRESETS[name]()

    def test_paper_values(self):
        p = MinLQGParams.paper()
        t = p.types[0]
        values = (t.A[0, 0], t.B[0, 0], t.sigma[0, 0], t.Q[0, 0], t.R[0, 0], t.M[0, 0])
        assert values == (0.1, 0.2, 1.5, 0.1, 5.0, 500.0)
        assert p.horizon == 2.0
        np.testing.assert_array_equal(p.destinations, [[-10.0], [10.0]])
        assert p.initial_mean[0] == 0.3 and p.initial_cov[0, 0] == 1.0
        assert preset("paper") == p
        assert preset("paper-q20").types[0].Q[0, 0] == 20.0
        assert preset("paper-q10").types[0].Q[0, 0] == 10.0

    def test_planar_destinations_on_a_triangle(self):
        d = preset("planar-3").destinations
        radii = np.linalg.norm(d, axis=1)
        np.testing.assert_allclose(radii, 4.0, rtol=1e-7)

    def test_hetero(self):
        p = preset("hetero-2")
        assert p.k == 2 and p.fractions == (0.6, 0.4)

    def test_unknown_preset(self):
        with pytest.raises(ValueError, match=r"unknown preset 'nope'; choose one of \["):
            preset("nope")


# ------------------------------------------------- inputs are what they claim to be
# (bad value, expected message fragment) for any real-array field called NAME.
BAD_REAL = [
    ("1.0", "NAME must be a finite real number or array, got '1.0'"),
    (True, "NAME must be a finite real number or array, got True"),
    (np.bool_(False), "NAME must be a finite real number or array, got np.False_"),
    (1 + 2j, r"NAME must be a finite real number or array; it holds complex numbers: \(1\+2j\)"),
    (np.array([1.0 + 0j]), "NAME must be a finite real number or array; it holds complex numbers"),
    (None, "NAME must be a finite real number or array, got None"),
    (np.zeros(0), r"NAME must not be empty, got shape \(0,\)"),
    ([[1.0], [2.0, 3.0]], "NAME must be a finite real number or array \\(a regular, non-ragged array\\)"),
    ([1.0, "a"], "NAME must be a finite real number or array; it holds strings"),
    (np.array([True]), "NAME must be a finite real number or array; it holds booleans"),
]


@pytest.mark.parametrize("name", ["A", "B", "sigma", "Q", "R", "M"])
@pytest.mark.parametrize(("value", "message"), BAD_REAL, ids=[repr(v)[:20] for v, _ in BAD_REAL])
def test_type_fields_must_be_real(name, value, message):
    with pytest.raises(ValueError, match=message.replace("NAME", name)):
        scalar_type(**{name: value})


@pytest.mark.parametrize("name", ["fractions", "destinations", "initial_mean", "initial_cov"])
@pytest.mark.parametrize(("value", "message"), BAD_REAL, ids=[repr(v)[:20] for v, _ in BAD_REAL])
def test_game_fields_must_be_real(name, value, message):
    if name == "destinations" and isinstance(value, np.ndarray) and value.size == 0:
        message = r"there must be at least one destination \(l >= 1\)"  # zero-size: l = 0
    if name == "fractions" and value is None:
        return  # None means equal fractions
    with pytest.raises(ValueError, match=message.replace("NAME", name)):
        params(**{name: value})


@pytest.mark.parametrize("value", ["2.0", True, 2 + 0j, None, np.zeros(0), [2.0], np.nan, np.inf, 0.0, -1.0])
def test_horizon_must_be_a_positive_real_number(value):
    with pytest.raises(ValueError, match=r"horizon must be a positive finite real number, got "):
        params(horizon=value)


@pytest.mark.parametrize("types", [None, 5, "abc", (), [scalar_type(), "x"], {"A": 1.0}])
def test_types_must_be_agent_types(types):
    with pytest.raises(ValueError, match=r"types must be one AgentType or a non-empty sequence of AgentType, got "):
        params(types=types)


def test_types_may_be_any_iterable():
    assert params(types=[scalar_type()]).types == params(types=(t for t in [scalar_type()])).types


BIG = 1.7e308  # near the largest float64: a symmetrisation A + A' would overflow


@pytest.mark.parametrize("name", ["Q", "R", "M"])
def test_indefinite_matrices_near_the_float_limit_are_rejected(name):
    bad = np.array([[BIG / 2, BIG], [BIG, BIG / 2]])  # eigenvalues 1.5 BIG and -0.5 BIG
    kind = "semi-definite" if name == "Q" else "definite"
    with pytest.raises(ValueError, match=f"{name} must be symmetric positive {kind}; its smallest eigenvalue is -8.5e"):
        planar_type(**{name: bad})


def test_initial_cov_near_the_float_limit():
    bad = np.array([[BIG / 2, BIG], [BIG, BIG / 2]])
    with pytest.raises(ValueError, match="initial_cov must be symmetric positive semi-definite; its smallest eigen"):
        MinLQGParams(types=planar_type(), destinations=[[0.0, 0.0]], initial_cov=bad)
    good = np.array([[BIG, 0.0], [0.0, BIG / 2]])  # eigenvalues BIG and 0.5 BIG: representable
    assert MinLQGParams(types=planar_type(), destinations=[[0.0, 0.0]], initial_cov=good).initial_cov[0, 0] == BIG
    # PSD, but its largest eigenvalue 1.5 BIG overflows (the covariance factor of the initial law was NaN)
    huge = np.array([[BIG, BIG / 2], [BIG / 2, BIG]])
    with pytest.raises(
        ValueError, match=r"initial_cov is too large for float64: its largest \|eigenvalue\| is 1.5 x 1.7e\+308"
    ):
        MinLQGParams(types=planar_type(), destinations=[[0.0, 0.0]], initial_cov=huge)


class TestMatricesBeyondFloat64:
    """Issue 21: a matrix with finite entries whose norm overflows float64 is refused with a clear message.

    ``[[a, -a], [-a, a]]`` with ``a = 1e308`` is positive semi-definite in exact arithmetic (eigenvalues 0
    and 2a), and the scaled check judges it so; but ``2a = inf``: ``Q v`` overflows for the unit vector
    ``v = (1, -1)/sqrt(2)``, and so do the costs and the Riccati equations. It is refused.
    """

    A308 = 1e308
    EDGE = np.array([[A308, -A308], [-A308, A308]])

    def test_the_issue_matrix_is_refused(self):
        msg = (
            r"Q is too large for float64: its largest \|eigenvalue\| is 2 x 1e\+308, so Q times a unit "
            r"vector exceeds the largest float64 \(1.8e\+308\) and the game's arithmetic"
        )
        with pytest.raises(ValueError, match=msg):
            planar_type(Q=self.EDGE)

    @pytest.mark.parametrize("name", ["Q", "R", "M"])
    def test_positive_definite_beyond_float64_is_refused(self, name):
        huge = np.array([[BIG, BIG / 2], [BIG / 2, BIG]])  # eigenvalues 1.5 BIG (overflows) and 0.5 BIG
        with pytest.raises(ValueError, match=rf"{name} is too large for float64: its largest \|eigenvalue\| is 1.5 x"):
            planar_type(**{name: huge})
        with pytest.raises(ValueError, match=f"{name} must be symmetric positive"):  # definiteness is judged first
            planar_type(**{name: -huge})

    def test_initial_cov(self):
        with pytest.raises(
            ValueError, match=r"initial_cov is too large for float64: its largest \|eigenvalue\| is 2 x"
        ):
            MinLQGParams(types=planar_type(), destinations=[[0.0, 0.0]], initial_cov=self.EDGE)

    @pytest.mark.parametrize("name", ["A", "B"])
    def test_dynamics_matrices(self, name):
        full = np.full((2, 2), self.A308)  # singular value 2e308
        with pytest.raises(ValueError, match=rf"{name} is too large for float64: its largest singular value is 2 x"):
            planar_type(**{name: full})

    def test_sigma(self):
        rotation = np.array([[BIG, BIG], [-BIG, BIG]])  # invertible, singular values sqrt(2) BIG (overflows)
        with pytest.raises(ValueError, match=r"sigma is too large for float64: its largest singular value is 1.41 x"):
            planar_type(sigma=rotation)
        assert planar_type(sigma=1e300).sigma[0, 0] == 1e300  # representable (the discretisation refuses its noise)

    @pytest.mark.parametrize("name", ["Q", "R", "M"])
    def test_the_largest_representable_matrices_pass(self, name):
        t = planar_type(**{name: np.diag([BIG, BIG / 2])})  # norm BIG: representable, accepted as before
        assert getattr(t, name)[0, 0] == BIG

    def test_a_game_file_names_the_field(self, tmp_path):
        game = MinLQGParams(types=planar_type(), destinations=[[0.0, 0.0]]).to_dict()
        game["types"][0]["Q"] = self.EDGE.tolist()
        path = tmp_path / "g.json"
        path.write_text(__import__("json").dumps(game))
        with pytest.raises(ValueError, match=r"g.json: types\[0\].Q: Q is too large for float64"):
            MinLQGParams.from_file(path)

    def test_presets_are_accepted_unchanged(self):
        from minlqg_env.params import PRESETS

        for name, make in PRESETS.items():
            p = make()
            assert p == MinLQGParams.from_dict(p.to_dict()), name


def test_asymmetry_near_the_float_limit_is_seen():
    with pytest.raises(ValueError, match="Q must be symmetric"):
        planar_type(Q=np.array([[BIG, BIG], [-BIG, BIG]]))


class TestScaleAwareDefiniteness:
    """Definiteness is judged relative to the matrix's own size, and the message says the rule."""

    @pytest.mark.parametrize("name", ["R", "M"])
    @pytest.mark.parametrize("value", [1e-13, 1e-300, 1e300, np.diag([1e-13, 2e-13])])
    def test_tiny_and_huge_positive_definite_matrices_pass(self, name, value):
        t = planar_type(**{name: value})
        assert np.all(np.linalg.eigvalsh(getattr(t, name)) > 0)

    @pytest.mark.parametrize("name", ["R", "M"])
    def test_tiny_negative_is_rejected_with_its_value(self, name):
        msg = (
            f"{name} must be symmetric positive definite; its smallest eigenvalue is -1e-13, and the rule is "
            r"smallest > 1e-12 x largest \|eigenvalue\| \(1e-13\)"
        )
        with pytest.raises(ValueError, match=msg):
            scalar_type(**{name: -1e-13})

    def test_relatively_singular_is_rejected_consistently(self):
        msg = (
            r"R must be symmetric positive definite; its smallest eigenvalue is 1e-13, and the rule is "
            r"smallest > 1e-12 x largest \|eigenvalue\| \(1\)"
        )
        with pytest.raises(ValueError, match=msg):
            planar_type(R=np.diag([1.0, 1e-13]))
        planar_type(R=np.diag([1.0, 1e-11]))  # above the threshold

    def test_semi_definite_rule(self):
        planar_type(Q=np.diag([1.0, -1e-13]))  # within -1e-12 x largest: round-off, accepted
        with pytest.raises(
            ValueError, match="Q must be symmetric positive semi-definite; its smallest eigenvalue is -1e-13"
        ):
            planar_type(Q=np.diag([-1e-13, 0.0]))  # tiny, but negative on its own scale
        with pytest.raises(
            ValueError,
            match=r"Q must be symmetric positive semi-definite; its smallest eigenvalue "
            r"is -1e-11, and the rule is smallest >= -1e-12 x largest",
        ):
            planar_type(Q=np.diag([1.0, -1e-11]))

    def test_sigma_invertibility_is_relative(self):
        assert scalar_type(sigma=1e-13).sigma[0, 0] == 1e-13
        with pytest.raises(
            ValueError,
            match=r"sigma must be invertible .* smallest singular value is 1e-13, and the "
            r"rule is smallest > 1e-12 x largest \(1\)",
        ):
            planar_type(sigma=np.diag([1.0, 1e-13]))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(destinations=("1", "2")), "destinations must be a finite real number or array; it holds strings"),
        (dict(destinations=(True, False)), "destinations must be a finite real number or array; it holds booleans"),
        (dict(Q="0.1"), "Q must be a finite real number or array, got '0.1'"),
        (dict(horizon="2"), "horizon must be a positive finite real number, got '2'"),
        (dict(initial_mean=None), "initial_mean must be a finite real number or array, got None"),
    ],
)
def test_paper_preset_checks_its_arguments(changes, message):
    with pytest.raises(ValueError, match=message):
        MinLQGParams.paper(**changes)
