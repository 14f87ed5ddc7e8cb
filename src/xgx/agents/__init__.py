"""xgx.agents"""
