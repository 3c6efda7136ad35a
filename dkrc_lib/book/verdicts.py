"""The rule of each claim: what a chapter measured in, a verdict out.

One function per claim of ``data/paper/claims.json``, named after it (``el-eom`` ->
:func:`el_eom`). A rule splits its claim into *parts* (what the paper says, one statement each),
decides each part by comparing a measurement, or the 95% interval of one over training seeds and
games (:mod:`dkrc_lib.evaluate.uncertainty`), with a threshold of the claim's registry entry
(:func:`threshold`, each with its reason), and returns a :class:`Judgement`: the parts' outcomes
and the verdict :func:`~dkrc_lib.evaluate.uncertainty.verdict` gives them (*reproduced* when every
part holds, *partly* when one holds and another fails, *not reproduced* when all fail,
*inconclusive* when an interval that straddles its threshold leaves it open).

A claim about a method is judged once per method (the paper's method as it states it, and the
book's working method): the chapter calls the same rule with each method's measurements and
records both (:meth:`~dkrc_lib.book.ledger.Ledger.record`, ``method=``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import paper
from ..evaluate import uncertainty as U
from ..evaluate.uncertainty import Interval

__all__ = ["Judgement", "threshold", "judge", "undecided", "el_eom", "zoh_matrices", "torque_one_move", "pcc_printed",
           "pcc_learned", "l2_controllable", "dkrc_b_matrix", "dkrc_samples", "all_starts", "dkrc_exact_upright",
           "mpc_plan_followed", "mpc_plan_outliers", "el_mpc_range", "dkrc_vs_el_time", "most_games", "ddpg_not_exact",
           "dkrc_less_training", "ddpg_deterministic", "deployment_patterns", "energy_lower", "robust_noise", "lunar_lander",
           "lander_plan_followed", "lander_drift_not_decoder", "RULES", "MIN_SEEDS", "METHODS", "LANDER_METHODS",
           "DDPG_PEERS"]


@dataclass(frozen=True)
class Judgement:
    """A claim's verdict and the outcome (holds, fails, inconclusive) of each of its parts, and for
    each inconclusive part what more seeds would decide (:func:`undecided`)."""

    verdict: str
    parts: dict[str, str] = field(default_factory=dict)
    undecided: list[dict] = field(default_factory=list)


METHODS = {"paper": "dkrc-faithful-mpc", "working": "dkrc-mpc"}
"""The controller each of a pendulum claim's two verdicts judges: the paper's DKRC as it states
it, and the book's working DKRC (each registry entry's ``methods`` names it first)."""
LANDER_METHODS = {"paper": "lander-dkrc-faithful-mpc", "working": "lander-dkrc-mpc"}
"""The same for the lander's claims."""
DDPG_PEERS = {"paper": "ddpg", "working": "sb3-ddpg"}
"""The DDPG each pendulum DKRC of :data:`METHODS` is compared with, at the same stage: the paper's
DKRC against DDPG with the paper's settings, the working DKRC against the well-kept DDPG (a
comparative claim's registry entry names both, ``"<DKRC> against <DDPG>"``)."""


def threshold(claim_id: str, name: str) -> float:
    """The threshold ``name`` of a claim, from its registry entry.

    Raises
    ------
    KeyError
        If the claim, or the threshold, is not in the registry.
    """
    thresholds = paper.claim(claim_id).get("thresholds", {})
    if name not in thresholds:
        raise KeyError(f"claim {claim_id!r} has no threshold {name!r}; it has {sorted(thresholds)}")
    return thresholds[name]["value"]


def judge(**parts: str) -> Judgement:
    """The judgement of a claim from its parts' outcomes (keyword: the part, value: its outcome)."""
    return Judgement(U.verdict(*parts.values()), {k: str(v) for k, v in parts.items()}, undecided(parts))


def undecided(parts: dict) -> list[dict]:
    """Each inconclusive part's interval, the threshold it straddles, the training seeds it was
    computed from (:func:`~dkrc_lib.evaluate.uncertainty.seeds_of`) and the seeds it would need to decide at its measured spread
    (:func:`~dkrc_lib.evaluate.uncertainty.seeds_to_decide`; None: no number does at this
    estimate, or the part had no interval to scale: a subset of too few seeds' games)."""
    out = []
    for part, outcome in parts.items():
        if outcome != "inconclusive":
            continue
        iv, t = getattr(outcome, "interval", None), getattr(outcome, "threshold", None)
        out.append({"part": part, "interval": None if iv is None else iv.text("{:.3g}"),
                    "threshold": t, "seeds": None if iv is None else U.seeds_of(iv),
                    "seeds_needed": None if iv is None or t is None else U.seeds_to_decide(iv, t)})
    return out


def _holds(flag: bool) -> str:
    return "holds" if flag else "fails"


MIN_SEEDS = 2
"""A part measured on a subset of the games (e.g. where both controllers end upright) is decided
only when that subset spans at least this many training seeds: the bootstrap of one seed's games is
no interval over seeds, and a firm outcome from it could flip with the next seed."""


def _on_subset(interval: Interval | None, outcome) -> str:
    """The outcome of a part measured on a subset of the games: inconclusive when there is no
    such game, or the games come from fewer than :data:`MIN_SEEDS` training seeds."""
    if interval is None:
        return U.Outcome("inconclusive")
    seeds = min(interval.seeds) if isinstance(interval.seeds, tuple) else interval.seeds
    return U.Outcome("inconclusive", interval) if seeds < MIN_SEEDS else outcome(interval)


# chapter 1: the Euler-Lagrange model

def el_eom(derived_is_paper: bool, max_step_gap: float) -> Judgement:
    """The derived equation of motion equals the paper's, and Gymnasium steps by it (the largest
    gap of one step below the tolerance)."""
    return judge(**{"the derived equation is the paper's": _holds(derived_is_paper),
                    "Gymnasium steps by it": _holds(max_step_gap < threshold("el-eom", "step_tolerance"))})


def zoh_matrices(a_agrees: bool, b_agrees: bool) -> Judgement:
    """Every printed entry of A_d, and of B_d, equals the ZOH of eq. ODE within printed precision."""
    return judge(**{"A_d as printed": _holds(a_agrees), "B_d as printed": _holds(b_agrees)})


def torque_one_move(closest_deg: float) -> Judgement:
    """Full torque from rest at the bottom, held in either direction, stays farther than
    ``margin_deg`` from upright (``closest_deg``: the closest either push comes). The static
    holding limit that explains it (arcsin 0.4) is a fact of the constants, not a measurement: the
    chapter shows it, the rule does not judge it."""
    return judge(**{"one move does not raise it": _holds(closest_deg > threshold("torque-one-move", "margin_deg"))})


def pcc_printed(r_low: float, r_high: float, printed_r: float) -> Judgement:
    """The printed matrices give the printed r: ``printed_r`` lies in the range of r that the
    matrices' rounding allows."""
    return judge(**{"the printed matrices give the printed r": _holds(r_low <= printed_r <= r_high)})


# chapter 2: the learned model

def pcc_learned(r: Interval, r_identity: float) -> Judgement:
    """A learned A[:3,:3] is highly correlated with A_d (above ``high_r``), and more than the
    identity matrix is (by ``identity_margin``): only then is the correlation evidence of learned
    dynamics."""
    return judge(**{"highly correlated": U.compare(r, threshold("pcc-learned", "high_r")),
                    "more than the identity": U.compare(r, r_identity + threshold("pcc-learned", "identity_margin"))})


def l2_controllable(full_rank: Interval, gain: Interval) -> Judgement:
    """The paper's lift gives a controllable pair (A, B): ``full_rank`` is the share of training
    seeds whose controllability matrix has full numerical rank N (an exact claim, "ensures": it
    holds only on every seed); and L2 is what makes it so: ``gain``, the log10 of the
    controllability matrix's inverse condition number with L2 minus without it (the same lift,
    data and seed trained without L2), lies above 0."""
    return judge(**{"the lifted pair is controllable": _holds(full_rank.low == 1.0),
                    "more controllable than without L2": U.compare(gain, 0.0)})


def dkrc_b_matrix(authority_ratio: Interval, error: Interval) -> Judgement:
    """The input authority of the learned model over the Euler-Lagrange model's is within
    ``authority_factor`` either way (two-sided), and its error ``horizon_steps`` ahead is below
    ``prediction_bound``."""
    factor = threshold("dkrc-b-matrix", "authority_factor")
    return judge(**{"B moves the state as B_d does": U.within(authority_ratio, 1 / factor, factor),
                    "it predicts": U.compare(error, threshold("dkrc-b-matrix", "prediction_bound"), higher=False)})


# chapter 3: DKRC's control

def dkrc_samples(success: Interval, samples: int, paper_samples: int) -> Judgement:
    """The controller succeeds on the random starts (above ``success``) from no more transitions
    than the paper's K."""
    return judge(**{"it controls": U.compare(success, threshold("dkrc-samples", "success")),
                    "from the paper's K": _holds(samples <= paper_samples)})


def all_starts(claim_id: str, paper_starts: Interval, random_starts: Interval) -> Judgement:
    """``dkrc-all-starts`` or ``ddpg-all-starts``: the success rate on the paper's five starts (every
    training seed's five games) and on the random starts, each above ``share``."""
    if claim_id not in ("dkrc-all-starts", "ddpg-all-starts"):
        raise ValueError(f"all_starts judges dkrc-all-starts or ddpg-all-starts, not {claim_id!r}")
    share = threshold(claim_id, "share")
    return judge(**{"the five paper starts": U.compare(paper_starts, share),
                    "any start": U.compare(random_starts, share)})


def mpc_plan_followed(gap: Interval) -> Judgement:
    """The mean distance between the plan and the executed state ``gap_steps`` ahead is below
    ``gap_bound``."""
    return judge(**{"the plan is followed": U.compare(gap, threshold("mpc-plan-followed", "gap_bound"), higher=False)})


def mpc_plan_outliers(near: Interval | None, wrap: Interval | None) -> Judgement:
    """The plan's outliers (each seed's largest gaps) lie near 0 and pi, and at the discontinuity
    of the paper's angle coordinate ([0, 2 pi) jumps at the upright, 0): in each region, the
    outliers' share over the share of all replanning times there is above ``concentration``
    (None: the games never enter the region, which decides nothing)."""
    c = threshold("mpc-plan-outliers", "concentration")

    def above(iv):
        return U.Outcome("inconclusive") if iv is None else U.compare(iv, c)

    return judge(**{"the outliers lie near 0 and pi": above(near),
                    "they come from the angle's jump at the upright": above(wrap)})


def el_mpc_range(basin_deg: Interval, paper_deg: float) -> Judgement:
    """The Euler-Lagrange MPC's range of starting angles (an interval: the angle grid's resolution)
    is the paper's within ``tolerance_deg`` (two-sided)."""
    tol = threshold("el-mpc-range", "tolerance_deg")
    return judge(**{"the paper's range": U.within(basin_deg, paper_deg - tol, paper_deg + tol)})


def dkrc_vs_el_time(settles: Interval, ratio: Interval | None, el_settles: bool, paper_ratio: float) -> Judgement:
    """From the paper's start, DKRC settles sooner than the Euler-Lagrange MPC, and in about the
    paper's share of its time (the ratio within ``ratio_tolerance`` of the paper's, two-sided).

    ``settles`` is the share of training seeds that settle; ``ratio`` the interval of the ratio
    of settling times (None when no seed settles, or when the Euler-Lagrange MPC never does).
    """
    if ratio is None:
        sooner = U.compare(settles, threshold("dkrc-vs-el-time", "settle_share")) if not el_settles else "fails"
        about = "fails"  # no ratio, or one of zero: not the paper's
    else:
        tol = threshold("dkrc-vs-el-time", "ratio_tolerance")
        sooner = U.compare(ratio, 1.0, higher=False)
        about = U.within(ratio, paper_ratio - tol, paper_ratio + tol)
    return judge(**{"sooner than the Euler-Lagrange MPC": sooner, "in about the paper's share of its time": about})


# chapter 5: the two methods side by side

def dkrc_exact_upright(upright: Interval, final_angle: Interval | None) -> Judgement:
    """DKRC ends upright (the success test) in more than ``share`` of the paper starts, and there at
    the exact goal (mean final |theta| below ``exact_angle``; None: never upright, the part fails;
    upright in games of fewer than :data:`MIN_SEEDS` training seeds: undecided)."""
    exact = "fails" if final_angle is None else _on_subset(final_angle, lambda iv: U.compare(
        iv, threshold("dkrc-exact-upright", "exact_angle"), higher=False))
    return judge(**{"upright at the end": U.compare(upright, threshold("dkrc-exact-upright", "share")),
                    "exactly upright": exact})


def most_games(claim_id: str, share: Interval | None, games: int) -> Judgement:
    """``similar-strategies``, ``ddpg-faster-right``, ``ddpg-smaller-torque``: the share of the games
    for which the statement holds is above ``most``.

    The statements say how two methods succeed (the way they swing up, how soon, with how much
    torque), so ``share`` is measured on the ``games`` where both do what is compared (both end
    upright; for ``ddpg-faster-right`` both settle): a game one method loses counts neither way.
    Fewer than ``min_games`` such games (None: no game), or games of fewer than :data:`MIN_SEEDS`
    training seeds: the comparison cannot be made, and the part is inconclusive."""
    if claim_id not in ("similar-strategies", "ddpg-faster-right", "ddpg-smaller-torque"):
        raise ValueError(f"most_games judges a claim of most games, not {claim_id!r}")
    if share is None or games < threshold(claim_id, "min_games"):
        outcome = U.Outcome("inconclusive")
    else:
        outcome = _on_subset(share, lambda iv: U.compare(iv, threshold(claim_id, "most")))
    return judge(**{"in most games": outcome})


def ddpg_not_exact(ddpg_final: Interval | None, offset: Interval | None) -> Judgement:
    """DDPG keeps a residual angle (its mean final |theta| above ``offset_floor``) where it ends
    upright, larger than DKRC's where both end upright (``offset``: DDPG's final |theta| minus
    ``offset_ratio`` times DKRC's, above 0). None, or games of fewer than :data:`MIN_SEEDS`
    training seeds: the part cannot be decided."""
    floor = _on_subset(ddpg_final, lambda iv: U.compare(iv, threshold("ddpg-not-exact", "offset_floor")))
    larger = _on_subset(offset, lambda iv: U.compare(iv, 0.0))
    return judge(**{"DDPG keeps an offset": floor, "larger than DKRC's": larger})


def dkrc_less_training(success: Interval, lead: Interval) -> Judgement:
    """DKRC reaches the goal (success above ``goal``) as effectively as DDPG (its success rate
    minus DDPG's above ``-as_effective``), each at its own recipe's budget. That the budgets
    differ (DKRC's transitions against DDPG's steps) is a fact of the two recipes, not a
    measurement: the chapter states it beside the verdict, the rule does not judge it."""
    return judge(**{"reaches the goal": U.compare(success, threshold("dkrc-less-training", "goal")),
                    "as effectively as DDPG": U.compare(lead, -threshold("dkrc-less-training", "as_effective"))})


def _enough(claim_id: str, interval: Interval | None, games: int, outcome) -> str:
    """A part measured on the games where both methods succeed: inconclusive with no such game,
    fewer than the claim's ``min_games``, or games of fewer than :data:`MIN_SEEDS` seeds."""
    if interval is None or games < threshold(claim_id, "min_games"):
        return U.Outcome("inconclusive")
    return _on_subset(interval, outcome)


def ddpg_deterministic(identical: Interval) -> Judgement:
    """DDPG "is indeed deterministic": its greedy policy, replaying a start, plays the same game
    (``identical``: the share of replays whose states and actions equal the first game's, every
    bit). An exact claim: one replay that differs disproves it, so the part holds only when every
    replay is identical."""
    return judge(**{"the same game from the same start": _holds(identical.low == 1.0)})


def deployment_patterns(cells_ratio: Interval | None, games: int) -> Judgement:
    """DKRC's deployment games visit more than ``more_diverse`` times as many grid cells as DDPG's,
    on the ``games`` both end upright (a game that wanders because it fails is no pattern of a
    strategy; fewer than ``min_games``: inconclusive)."""
    more = threshold("deployment-patterns", "more_diverse")
    return judge(**{"more diverse": _enough("deployment-patterns", cells_ratio, games,
                                            lambda iv: U.compare(iv, more))})


def energy_lower(written: Interval | None, mechanical: Interval | None, games: int) -> Judgement:
    """DKRC's mean energy minus DDPG's is below 0, on the ``games`` both end upright (a game that
    stays low because it fails counts neither way; fewer than ``min_games``: inconclusive), in each
    of the claim's two readings: the paper's term as written (1/2 thetadot^2 + cos theta + u) and
    the mechanical energy it plausibly means."""
    def lower(iv):
        return U.compare(iv, 0.0, higher=False)

    return judge(**{"lower energy (the paper's term)": _enough("energy-lower", written, games, lower),
                    "lower mechanical energy": _enough("energy-lower", mechanical, games, lower)})


# chapter 6: noise

def robust_noise(dkrc: Interval, ddpg: Interval, lead: Interval) -> Judgement:
    """Under the noise DKRC succeeds in more than ``most`` of the games (the paper's 3 of 5), DDPG
    in at most ``ddpg_fails`` (its 0 of 5), and DKRC's success rate leads DDPG's by ``margin``."""
    return judge(**{"DKRC succeeds in most games": U.compare(dkrc, threshold("robust-noise", "most")),
                    "DDPG fails nearly all": U.compare(ddpg, threshold("robust-noise", "ddpg_fails"), higher=False),
                    "DKRC is the more robust": U.compare(lead, threshold("robust-noise", "margin"))})


# chapter 7: the lander

def lunar_lander(landed: Interval, mean_return: Interval) -> Judgement:
    """The lander is guided to the landing zone (mean return above Gymnasium's ``return``) and
    landed (the share of games landed above ``land_share``)."""
    return judge(**{"guided to the landing zone": U.compare(mean_return, threshold("lunar-lander", "return")),
                    "landed": U.compare(landed, threshold("lunar-lander", "land_share"))})


def lander_plan_followed(near_far: Interval | None, growth: Interval | None) -> Judgement:
    """The plan is followed precisely near its start (a game's gap over its first ``near_steps``
    below ``drift_ratio`` times the gap over its last ``far_steps``) and drifts along it (a game's
    mean gap in the middle of its plans minus that over their first ``near_steps``, above
    ``growth``). None: no game's plans reach that far, nothing to compare, and the part fails."""
    precise = "fails" if near_far is None else U.compare(
        near_far, threshold("lander-plan-followed", "drift_ratio"), higher=False)
    drifts = "fails" if growth is None else U.compare(growth, threshold("lander-plan-followed", "growth"))
    return judge(**{"precise near the start": precise, "drifts later": drifts})


def lander_drift_not_decoder(share: Interval | None) -> Judgement:
    """The plan's drift comes from planning open loop, not from the encoder-decoder the plan is
    read through: ``share``, a game's mean decoder error at its executed states (the (x, y) of
    dec(z(x)) against x) over its plans' mean distance from execution over their last
    ``far_steps`` steps, lies below ``decoder_share``. None: no plan reaches that far, nothing to
    compare, and the part fails."""
    small = "fails" if share is None else U.compare(
        share, threshold("lander-drift-not-decoder", "decoder_share"), higher=False)
    return judge(**{"the decoder's error is a small share of the drift": small})


RULES = {
    "el-eom": el_eom, "zoh-matrices": zoh_matrices, "torque-one-move": torque_one_move, "pcc-printed": pcc_printed,
    "pcc-learned": pcc_learned, "l2-controllable": l2_controllable, "dkrc-b-matrix": dkrc_b_matrix, "dkrc-samples": dkrc_samples,
    "dkrc-all-starts": all_starts, "dkrc-exact-upright": dkrc_exact_upright, "mpc-plan-followed": mpc_plan_followed, "mpc-plan-outliers": mpc_plan_outliers,
    "el-mpc-range": el_mpc_range, "dkrc-vs-el-time": dkrc_vs_el_time, "ddpg-all-starts": all_starts,
    "similar-strategies": most_games, "ddpg-faster-right": most_games, "ddpg-smaller-torque": most_games,
    "ddpg-not-exact": ddpg_not_exact, "dkrc-less-training": dkrc_less_training, "ddpg-deterministic": ddpg_deterministic,
    "deployment-patterns": deployment_patterns, "energy-lower": energy_lower, "robust-noise": robust_noise,
    "lunar-lander": lunar_lander, "lander-plan-followed": lander_plan_followed,
    "lander-drift-not-decoder": lander_drift_not_decoder,
}
"""The rule of every claim of the registry (a test checks that none is missing)."""
