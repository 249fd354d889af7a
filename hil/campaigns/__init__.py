"""Campaigns: many runs as one job on Dask (the file format in
campaign_file.py; one task's run in campaign_task.py; the results and
aggregates in campaign_results.py; the program is hil/campaign.py)."""
