"""``python -m tasks``: print every registered task id."""

from tasks import list_tasks

if __name__ == "__main__":
    for task_id in list_tasks():
        print(task_id)
