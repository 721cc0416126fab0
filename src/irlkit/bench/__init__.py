"""The reward-recovery benchmark: tasks x demonstrators x methods x seeds, judged by the truth."""
