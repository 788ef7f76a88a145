"""Exit statuses shared by every command (kept apart from ``cli`` so commands never import it)."""

EXIT_OK = 0
EXIT_PROBLEMS = 1      # the command ran and found problems (e.g. `maze check`)
EXIT_USER_ERROR = 2    # bad input: file, arguments, device
EXIT_INTERRUPTED = 130
