"""The ``annotate`` flow: a spec's annotation (stages and boxes, automatic or from the spec) written as
the editable ``AnnotationSet`` file a spec's ``annotation: {file: ...}`` reads.

It runs the ``annotate`` task ``generate`` runs (cached alike, so a ``generate`` of the same spec
afterwards reuses it), writes the file atomically and attaches the annotation to its run.
"""

from __future__ import annotations

from prefect import flow
from prefect.runtime import flow_run

from flows import artifacts
from flows.models import AnnotateParams, AnnotateResult
from tasks.caching import bind
from tasks.generate import annotate as annotate_task
from tasks.generate import inputs_fingerprint, save_annotations


@flow(name="annotate", persist_result=False)
def annotate(params: AnnotateParams) -> AnnotateResult:
    """Annotate ``params.spec``'s source episodes into ``params.out``."""
    spec = params.spec.resolve()
    plan = bind(annotate_task, params.results)(spec, inputs_fingerprint(spec))
    path = save_annotations(params.out, plan)
    artifacts.annotation(plan.spec.name, plan.annotations)
    return AnnotateResult(
        flow_run_id=str(flow_run.id), spec=str(spec), path=str(path), episodes=len(plan.annotations)
    )
