"""``dovsg bench longterm``: the paper's long-term evaluation in simulation (issue 13).

Modules: :mod:`.trialset` (rooms, scans, memories, seeded trials), :mod:`.methods` (dovsg,
static, rebuild), :mod:`.episode` (one trial by one method), :mod:`.criteria`, :mod:`.scoring`
(SCDA, SGA, rates, efficiency), :mod:`.runner` (parallel, resumable, budget), :mod:`.report`,
:mod:`.plots`. The protocol is in ``docs/longterm.md``.
"""
