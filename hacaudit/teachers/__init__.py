"""Teachers: black-box experts that act for a while during training.

A teacher is any callable from an observation to an env action. It is never
used in evaluation.
"""

from hacaudit.teachers.registry import Teacher, make_teacher

__all__ = ["Teacher", "make_teacher"]
