"""Which evaluation is best (the checkpoint a run keeps in checkpoints/best.pt)."""

from __future__ import annotations

from racing.experiment.runs.eval_episodes import EpisodeOutcome, EvalResult, eval_score


def outcome(completion: float, lap: bool, position: int, num_cars: int = 3) -> EpisodeOutcome:
    return EpisodeOutcome(
        completion_pct=completion, race_finished=lap, race_time=12.0 if lap else None,
        offtrack=0, crashes=0 if lap else 1, status="lap_complete" if lap else "crashed",
        position=position, overtakes=0, num_cars=num_cars, ret=0.0, steps=100,
    )  # fmt: skip


def test_against_bots_the_winner_beats_a_safe_trailer() -> None:
    # Trails the bots round every lap, never wins; against one that wins half and crashes half.
    trailer = EvalResult({"car_0": [outcome(100.0, True, 3)] * 4}, race=True)
    winner = EvalResult(
        {"car_0": [outcome(100.0, True, 1)] * 2 + [outcome(60.0, False, 2)] * 2}, race=True
    )
    assert eval_score(winner) > eval_score(trailer)


def test_without_bots_the_weakest_cars_completion_decides() -> None:
    # Stage 3: two learners; one result has a car that wins but the other car crashes.
    a = EvalResult(
        {"car_0": [outcome(100.0, True, 1, 2)], "car_1": [outcome(40.0, False, 2, 2)]}, race=True
    )
    b = EvalResult(
        {"car_0": [outcome(100.0, True, 2, 2)], "car_1": [outcome(100.0, True, 1, 2)]}, race=True
    )
    assert eval_score(b) > eval_score(a)
    # Time trial: completion first.
    slow = EvalResult({"car_0": [outcome(100.0, True, 1, 1)]})
    short = EvalResult({"car_0": [outcome(50.0, False, 1, 1)]})
    assert eval_score(slow) > eval_score(short)
