"""Synthetic human demonstrations: a procedural MANO-21 hand, grasp synthesis, motion primitives, tasks."""

from unibyd.human.synth.tasks import OBJECTS, TASKS, synthesize

__all__ = ["OBJECTS", "TASKS", "synthesize"]
