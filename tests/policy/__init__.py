"""Tests of umigen.policy: models, preprocessing, Lance data, training, checkpoints, evaluation."""
