"""Learners from imperfect demonstrations (plain arrays; never imports MuJoCo).

>>> from ringrail.learners import make_learner, available_learners
>>> learner = make_learner("proposed", random_state=0).fit(X, labels)  # doctest: +SKIP
>>> Y = learner.reproduce(500)  # doctest: +SKIP

Built-in learners: "gmm" (GMM/GMR on all demos), "tlfsd" (Hertel & Ahmadzadeh) and
"proposed" (GMM + DMM + multi-objective optimisation). Other installed packages can
add learners under the entry-point group ``ringrail.learners``.
"""

from ringrail.learners.base import (
    ENTRY_POINT_GROUP,
    BaseLearner,
    available_learners,
    get_learner_factory,
    make_learner,
    register_learner,
)
from ringrail.learners.gmm import GMMLearner
from ringrail.learners.proposed import ProposedLearner
from ringrail.learners.tlfsd import TLFSDLearner

__all__ = [
    "ENTRY_POINT_GROUP",
    "BaseLearner",
    "GMMLearner",
    "ProposedLearner",
    "TLFSDLearner",
    "available_learners",
    "get_learner_factory",
    "make_learner",
    "register_learner",
]
