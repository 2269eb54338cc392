"""sim/reporting"""
