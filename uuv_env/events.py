"""Reform events: when they fire, the leader plans new target slots from what it knows.

A scenario either lists :class:`uuv_env.scenarios.Event` objects (timed or state-based, possibly
switching to another formation) or gives plain ``reform_times`` (the same formation, replanned
at those times). Either way the planner works from the leader's picture: its own position now
and the others' positions from its latest, delayed messages (docs/environment.md).

Under the link layer of ``uuv_env/link.py`` (TDMA, ALOHA, a broadcast ``message_period``, a
modem's time on air) a held message can be a frame old, tens of seconds, and the senders' ages
differ. The reform events then place every sender where its message puts it *in the formation
frame at the message's send time*, carried to now with the reference (the sender is taken to hold
its place in the moving formation): a 34 s old position read in today's formation frame would
put a vehicle 40 m behind where it sails, scramble the assignment and delay a state-based event
by a frame. A vehicle the leader has not heard from since the reset (its held message is the
reset state, send step 0: under TDMA the vehicles late in the frame at an event early in the
first frame) is placed at its slot now, where it was told to be: its reset position, 3-5 m off
its slot, mis-ordered the planned single file of ``obstacle-real-v1``. Without the link layer
(ideal broadcast, delays of a few control periods) the picture is the positions as received,
read in the formation frame now (the v1 convention, pinned by ``tests/data/v1_digests.json``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .manoeuvres import FixedReferences

__all__ = ["ReformEvents"]


class ReformEvents:
    """The reform-event stage of one scenario.

    Args:
        scenario: the :class:`uuv_env.scenarios.Scenario` (events, reform times, reference).
        tasks: its formations (``Scenario.tasks(config)``).
        planner: the slot planner (``uuv_env.planning.make_planner``).
        leader: index of the vehicle whose picture the planner uses.
    """

    def __init__(self, scenario, tasks: Sequence, planner, leader: int, references=None) -> None:
        self.scenario, self.tasks, self.planner, self.leader = scenario, tuple(tasks), planner, leader
        #: each environment's reference (:mod:`uuv_env.manoeuvres`); default the scenario's path
        self.references = references if references is not None else FixedReferences(scenario.reference)
        self.n = tasks[0].num_slots
        self._events = tuple(scenario.events)
        self._reform_times = np.array(scenario.reform_times, dtype=float)
        self._sent: np.ndarray | None = None  # send steps (B, N, N) of the held messages, this step
        self._period: float | None = None

    def apply(self, st, t: np.ndarray, known: Callable[[], np.ndarray],
              planner_rngs: Sequence[np.random.Generator], sent: np.ndarray | None = None,
              control_period: float | None = None) -> None:
        """Fire the events due at times ``t`` (B,) and update the slots in the core state
        ``st`` in place. ``known()`` returns the messages each vehicle holds (B, N, N, 12);
        ``sent`` (B, N, N) the send step of each held message, given under the link layer
        (module docstring), else None; ``control_period`` (s) converts it to time."""
        if sent is not None and control_period is None:
            raise ValueError("sent given without control_period: the send steps need the period (s)")
        self._sent, self._period = sent, control_period
        if self._events:
            self._scenario_events(st, t, known, planner_rngs)
        else:
            self._timed(st, t, known, planner_rngs)

    def _timed(self, st, t, known, rngs) -> None:
        times = self._reform_times
        if times.size == 0:
            return
        nxt = np.minimum(st.reform_index, times.size - 1)
        due = (st.reform_index < times.size) & (t >= times[nxt] - 1e-9)
        if not due.any():
            return
        idx = np.flatnonzero(due)
        view = self._leader_picture(st, known, idx)  # gathered once for every due environment
        for row, b in enumerate(idx):
            # The leader plans from what it knows: its own state now, the others delayed.
            pic = view[row]
            sample = self.references.at(np.array([b]), t[b:b + 1])
            pf = sample.to_formation_frame(pic[None])[0]
            plan = self.planner.plan(pf, self.tasks[0], rngs[b])
            st.delta[b], st.group[b] = plan.slots, plan.group
            st.reform_index[b] += 1
            moved = int(np.sum(plan.assignment != st.assignment[b]))
            st.assignment[b] = st.last_assignment[b, 0] = plan.assignment
            st.metrics.trigger(b, t[b], moved)

    def _leader_picture(self, st, known, envs: np.ndarray) -> np.ndarray:
        """Positions (E, N, 2), world, of every vehicle as the leader knows them in ``envs``:
        its own now, the others from its latest (delayed) messages."""
        view = known()[envs, self.leader, :, :2].astype(np.float64)
        if self._sent is not None:
            now = st.step[envs] * self._period
            view = self._carried(view, envs, now)
            unheard = self._sent[envs, self.leader] == 0  # (E, N): only the reset message held
            if unheard.any():  # told its slot at reset: it is taken to sail there
                slots = self.references.at(envs, now).slots(st.delta[envs])[0]
                view = np.where(unheard[..., None], slots, view)
        view[:, self.leader] = st.phys[:2, envs, self.leader].T
        return view

    def _carried(self, view: np.ndarray, envs: np.ndarray, now: np.ndarray) -> np.ndarray:
        """Received positions (E, N, 2) moved from each message's send time to ``now`` (E,) with
        the reference: the formation-frame position at the send time, placed in today's frame."""
        out = np.empty_like(view)
        for row, b in enumerate(envs):
            sent = self._sent[b, self.leader].astype(np.float64) * self._period  # (N,)
            then = self.references.at(np.full(len(sent), b), sent).to_formation_frame(
                view[row][:, None])[:, 0]  # (N, 2)
            ref = self.references.at(np.array([b]), now[row:row + 1])
            c, s = np.cos(ref.heading[0]), np.sin(ref.heading[0])
            out[row, :, 0] = ref.position[0, 0] + c * then[:, 0] - s * then[:, 1]
            out[row, :, 1] = ref.position[0, 1] + s * then[:, 0] + c * then[:, 1]
        return out

    def _scenario_events(self, st, t, known, rngs) -> None:
        """``Scenario.events``: ``reassigned`` is counted against the slot each vehicle last
        held in that formation (slot i if never flown)."""
        events = self._events
        k = np.minimum(st.reform_index, len(events) - 1)
        pending = st.reform_index < len(events)
        if not pending.any():
            return
        due = np.zeros(len(t), bool)
        clear = []
        for b in np.flatnonzero(pending):
            ev = events[k[b]]
            if ev.timed:
                due[b] = t[b] >= ev.time - 1e-9
            elif t[b] >= ev.min_time - 1e-9:
                clear.append(b)
        if clear:
            envs = np.array(clear)
            pic = self._leader_picture(st, known, envs)
            for row, b in enumerate(clear):
                ev = events[k[b]]
                ahead = (pic[row] - np.asarray(ev.clear_point)) @ np.asarray(ev.clear_direction, float)
                due[b] = bool(np.all(ahead > 0.0))
        if not due.any():
            return
        idx = np.flatnonzero(due)
        pic = self._leader_picture(st, known, idx)
        for row, b in enumerate(idx):
            ev = events[k[b]]
            task = self.tasks[ev.task]
            sample = self.references.at(np.array([b]), t[b:b + 1])
            pf = sample.to_formation_frame(pic[row][None])[0]
            plan = self.planner.plan(pf, task, rngs[b])
            before = st.last_assignment[b, ev.task]
            before = np.arange(self.n) if before[0] < 0 else before
            moved = int(np.sum(plan.assignment != before))
            st.delta[b], st.group[b] = plan.slots, plan.group
            st.task_index[b] = ev.task
            st.assignment[b] = st.last_assignment[b, ev.task] = plan.assignment
            st.reform_index[b] += 1
            st.metrics.trigger(b, t[b], moved)
