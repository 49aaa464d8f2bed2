# Tuned gains of the compared controllers, written by `make tune`
# (elhs_lab.comparison.tuning: Latin hypercube over documented bounds, then Nelder-Mead,
# the same budget for every controller, noise seed 2; convergence in
# results/tuning.json).
budget: 320
gains:
  asmc:
    controller.asmc.k1: 1.1507452532261353
    controller.asmc.k3: 1456.046341605309
    controller.asmc.ks: 0.12490112700851604
    controller.asmc.lam: 9.556900618733712
  bceso:
    controller.bceso.k1: 366.80077887297716
    controller.bceso.k2: 379.8381180816541
    controller.bceso.k3: 361.2616296617684
    observer.h_source: observer
    observer.l1: 20.065507212830017
    observer.substeps: 10
  gismc_ppc:
    controller.gismc_ppc.kappa0: 33.7529875002078
    controller.gismc_ppc.kappa1: 0.026924634694945014
    controller.gismc_ppc.kappa2: 5.531628986223843
    controller.gismc_ppc.observer_bandwidth_rad_s: 1027.4146170240883
  pid:
    controller.pid.kd: 0.00010844611553421936
    controller.pid.ki: 16691.9955324133
    controller.pid.kp: 414.7822038453242
  pidff:
    controller.pidff.kd: 1.4698890177758053e-05
    controller.pidff.ki: 11133.244317613127
    controller.pidff.kp: 471.9837514919243
    controller.pidff.kv: 3.172410639378018
method: latin-hypercube + nelder-mead (log space)
report:
  asmc:
    best_cost: 201.97552420987782
    best_cost_at_half_budget: 202.04142831512013
    configuration: {}
    evaluations: 320
    improvement_pct: 0.03262974833219297
    published_gains_cost: 1942.8916666666667
    seed: 9
  bceso:
    best_cost: 0.14828067497673994
    best_cost_at_half_budget: 0.14842239784279831
    configuration:
      observer.h_source: observer
      observer.substeps: 10
    evaluations: 320
    improvement_pct: 0.09557743521238089
    published_gains_cost: 1947.4750000000001
    seed: 9
  gismc_ppc:
    best_cost: 0.041301950313360924
    best_cost_at_half_budget: 0.041907292447013335
    configuration: {}
    evaluations: 320
    improvement_pct: 1.4656502394188051
    published_gains_cost: 0.06352202211994334
    seed: 9
  pid:
    best_cost: 0.0947641185453498
    best_cost_at_half_budget: 0.0947641185453498
    configuration: {}
    evaluations: 320
    improvement_pct: 0.0
    published_gains_cost: 2.8379319549791004
    seed: 9
  pidff:
    best_cost: 0.054463537443731724
    best_cost_at_half_budget: 0.05483959935296509
    configuration: {}
    evaluations: 320
    improvement_pct: 0.6904838115259947
    published_gains_cost: 1837.8666666666666
    seed: 9
