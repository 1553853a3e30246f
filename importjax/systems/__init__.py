"""One run of one method: hyperparameters, the problem, rollouts, losses, the methods and the trainer."""
