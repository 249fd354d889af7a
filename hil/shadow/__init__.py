"""Shadow checks: every node step re-run by the float64 reference on the node's
own inputs.
"""
