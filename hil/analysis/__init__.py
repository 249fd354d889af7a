"""After (or beside) a run: closed-loop runs without nodes, metrics, figures,
run records.
"""
