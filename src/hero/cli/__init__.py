"""The `hero` command: thin over the parts above."""
