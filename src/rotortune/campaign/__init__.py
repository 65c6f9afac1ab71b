"""Campaigns: many simulations at once, on one process or a cluster.

- `rotortune.campaign.plants`: the random plants of a check (stated distributions, sample i
  drawn from (seed, i)) and their kernel arrays.
- `rotortune.campaign.check`: a `Campaign` of gains on a vehicle, flown sample by sample in
  chunks on any `concurrent.futures.Executor` (`fly`), and the replay of one sample.
- `rotortune.campaign.certificate`: the samples reduced to a certificate: the fraction
  that flies with its one-sided 95 % Clopper-Pearson lower bound, margins and tracking
  quantiles, the worst samples.
- `rotortune.campaign.cluster`: a Dask executor (a local cluster of one-thread worker
  processes, or an existing scheduler), its workers set up once.
"""
