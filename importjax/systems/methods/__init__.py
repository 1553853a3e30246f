"""Methods by id: each file states only what differs (its groups, loss terms and test policy)."""

from importjax.systems.methods.base import Method
from importjax.systems.methods.import_ import Import, ImportBeta0
from importjax.systems.methods.informed import Informed
from importjax.systems.methods.rnn import RNN
from importjax.systems.methods.ti import TaskInference
from importjax.systems.methods.ts import ThompsonSampling
from importjax.systems.methods.ucb import UCB, SlidingWindowUCB
from importjax.systems.methods.varibad import VariBAD

METHODS: dict[str, type[Method]] = {
    cls.name: cls
    for cls in (
        UCB,
        SlidingWindowUCB,
        ThompsonSampling,
        RNN,
        TaskInference,
        VariBAD,
        ImportBeta0,
        Import,
        Informed,
    )
}

__all__ = ["METHODS", "Method"]
