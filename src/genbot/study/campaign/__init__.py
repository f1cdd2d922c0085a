"""Run a `CountPlan` on a zoo: experts accumulate in the zoo one by one, students and their
evaluations join it, and the curve is rebuilt from whatever the zoo holds (issue 25).

Stages, each resumable and each skipped where the zoo already has its result:
1. experts: the first `max_experts` of `training_queue` (below-gate experts' second chances, then
   the training robots the zoo lacks, in plan order) are trained and added to the zoo with their
   evaluation under the zoo's protocol (a run kept in the zoo as unfinished,
   `store.add_unfinished`, goes on from its state instead of from scratch);
2. the gate: the curve uses the longest prefix of the plan's training order present in the zoo
   (so a later expert never reshuffles earlier subsets), and of it the experts at or above the gate;
3. students: per count, `seeds` subsets of the passed experts (disjoint blocks in plan order while
   they fit, else a seeded draw; a subset the zoo already holds a student for stands while its
   robots pass, so neither a second chance that passes nor a grown pool undoes trained students),
   plus the C8 students that share one robot's data volume;
   demonstrations are regenerated from the zoo experts (cheap, never stored), each student is
   distilled offline, evaluated on the test robots and on its own robots, and stored in the zoo
   with those evaluations (`student/<plan>/<name>`);
4. the report (`report`).

`from_zoo` does no training and no evaluation: it rebuilds the report from the zoo's entries and
the zero-action baseline the zoo keeps at `study/<plan>/baseline.json`.

The modules, in the order the stages use them: `experts`, `design`, `students` (with `evaluation`),
`clips` and `report`; `run` strings them together.
"""

from genbot.study.campaign.run import run_campaign

__all__ = ["run_campaign"]
