"""Deployments: regeneration triggered by a finished collection session and on a cron schedule, served
by this process (``prefect.serve``) or registered on a ``process`` work pool; and an inbox watcher that
ingests new session folders (emitting the collection event)."""
