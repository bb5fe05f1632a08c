"""``buccalmass cycle``: the closed loop's periodic orbit, its stability and its response to load."""
