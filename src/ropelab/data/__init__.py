"""ropelab.data"""
