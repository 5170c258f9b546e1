"""ropelab.plan"""
