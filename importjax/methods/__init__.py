"""Methods by id: each file states only what differs (its groups, loss terms and test policy)."""

from importjax.methods.base import Method
from importjax.methods.import_ import Import, ImportBeta0
from importjax.methods.informed import Informed
from importjax.methods.rnn import RNN
from importjax.methods.ti import TaskInference
from importjax.methods.ts import ThompsonSampling
from importjax.methods.ucb import UCB, SlidingWindowUCB

METHODS: dict[str, type[Method]] = {
    cls.name: cls
    for cls in (UCB, SlidingWindowUCB, ThompsonSampling, RNN, TaskInference, ImportBeta0, Import, Informed)
}

__all__ = ["METHODS", "Method"]
