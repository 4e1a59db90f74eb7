"""The report layer: files and plots made from the results the studies return (no study imports it)."""
