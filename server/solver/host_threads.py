"""How many host threads a CPU step runs on: chosen by measuring both, again and again.

Two host threads make the paper scene 1.4-1.7x faster on a quiet 2-core VM, but a
neighbour on the other core (the hub, the client's haptic loop, the hypervisor's steal
of ~25 %) keeps one thread waiting at every barrier: then one thread is faster, up to 2x
(measured 2026-12-21: 200 against 98-119 steps/s). Which one wins changes with the host's
load, so the solver times steps at both widths side by side now and then and steps at the
faster one in between. A step's results are the same bits at either width (each
particle's sums stay in one thread), so the choice changes only the time a step takes.
"""

from __future__ import annotations

import statistics


class HostThreadChooser:
    """Picks the width (host threads) of the next step from the measured times of steps.

    A trial runs the two widths in turns of `turn_steps` steps (a change of load hits both
    alike), `turns` turns each; a turn's first step is not counted (after a step on one
    thread the second core may be asleep: waking it is the switch's cost, not the width's).
    The faster by median wins and steps alone for a run, then the next trial. A run is
    `first_run_steps` long after a trial that changed the winner (a wrong pick, e.g. in
    a scene's start transient, is soon put right) and twice the last, up to
    `max_run_steps`, after one that kept it (a trial costs little once the choice holds).
    A run ends early when the median of its last 2 * `turn_steps` steps grows past
    `slower` times the trial's, or past the loser's in the trial (the load changed: on a
    shared VM two threads swing 0.5-1.8x one thread's rate from minute to minute, one
    thread far less). Within `margin` one thread wins: it leaves a core to the host's
    other work.
    """

    def __init__(self, wide: int, turn_steps: int = 4, turns: int = 2,
                 first_run_steps: int = 16, max_run_steps: int = 256, margin: float = 0.05,
                 slower: float = 1.5) -> None:
        if (wide < 2 or turn_steps < 2 or turns < 1 or first_run_steps < 1
                or max_run_steps < first_run_steps or margin < 0.0 or slower <= 1.0):
            raise ValueError("wide >= 2, turn_steps >= 2, turns >= 1, 1 <= first_run_steps "
                             "<= max_run_steps, margin >= 0 and slower > 1")
        self.widths = (wide, 1)
        self.turn_steps = turn_steps
        self.first_run_steps = first_run_steps
        self.max_run_steps = max_run_steps
        self.margin = margin
        self.slower = slower
        # the trial's widths step by step
        self._trial = [w for _ in range(turns) for w in self.widths for _ in range(turn_steps)]
        self.trials = 0  # trials completed
        self.steps = {w: 0 for w in self.widths}  # steps recorded at each width
        self.restart()

    def restart(self) -> None:
        """A new layout (scenes added or removed): its steps cost differently, try anew."""
        self.chosen = self.widths[0]  # until a trial ends
        self.run_length = 0  # of the current run (0: none yet)
        self._at = 0  # the next step's place in the trial
        self._samples: dict[int, list[float]] = {w: [] for w in self.widths}
        self._run_left = 0  # steps at `chosen` before the next trial
        self._expected = 0.0  # the trial's median step time at `chosen`, s
        self._loser = 0.0  # and at the other width, s
        self._recent: list[float] = []  # the run's last step times, s

    def width(self) -> int:
        """The host threads the next step runs on."""
        return self.chosen if self._run_left > 0 else self._trial[self._at]

    def record(self, width: int, seconds: float) -> None:
        """The measured time of a step that ran at `width` (the one width() gave)."""
        self.steps[width] += 1
        if self._run_left > 0:
            self._run_left -= 1
            recent = self._recent
            recent.append(seconds)
            if len(recent) == 2 * self.turn_steps:
                if statistics.median(recent) > min(self.slower * self._expected, self._loser):
                    self._run_left = 0  # the load changed: try both again now
                recent.clear()
            return
        trial, at = self._trial, self._at
        if at > 0 and trial[at - 1] == width:  # not a turn's first step
            self._samples[width].append(seconds)
        self._at = at + 1
        if self._at < len(trial):
            return
        wide, narrow = (statistics.median(self._samples[w]) for w in self.widths)
        winner = self.widths[0] if wide < narrow * (1.0 - self.margin) else 1
        kept = self.run_length > 0 and winner == self.chosen
        self.run_length = (min(2 * self.run_length, self.max_run_steps) if kept
                           else self.first_run_steps)
        self.chosen = winner
        self._expected, self._loser = (wide, narrow) if winner != 1 else (narrow, wide)
        self._recent = []
        self.trials += 1
        self._at = 0
        self._samples = {w: [] for w in self.widths}
        self._run_left = self.run_length
