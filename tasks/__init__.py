"""One Prefect task per pipeline step, thin and cached by content (``tasks.caching``), calling ``umigen``.

Modules: ``ingest`` (session folder → calibrated episode), ``generate`` (annotate a job, generate one
source × placement branch), ``materialise`` (one Lance commit), ``policy`` (train, evaluate), ``sim``
(scripted-expert episodes), ``example`` (the bundled example's sessions and spec). ``checks`` and
``export`` hold Prefect-free helpers the CLI uses before any flow starts.
"""
