"""A planner optimizer: two rounds of random shooting, the better of the two bests."""

from ropelab.plan.optimizers import OPTIMIZERS, random_shooting


@OPTIMIZERS.add("best_of_two", rounds=lambda search: 2)
def best_of_two(image, rng, search, score):
    first = random_shooting(image, rng, search, score)
    second = random_shooting(image, rng, search, score)
    return min(first, second, key=lambda best: best[1])
