"""The three tasks of the paper's appendix A.1.4."""

from skill_envs.tasks.base import Task
from skill_envs.tasks.push import Push
from skill_envs.tasks.reach import Reach
from skill_envs.tasks.slide import Slide

TASKS: dict[str, type[Task]] = {"Reach": Reach, "Push": Push, "Slide": Slide}


def make_task(name: str, **kwargs) -> Task:
    """An instance of the task called ``name``; a clear error lists the known names."""
    try:
        cls = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; expected one of {sorted(TASKS)}") from None
    return cls(**kwargs)


__all__ = ["TASKS", "Push", "Reach", "Slide", "Task", "make_task"]
