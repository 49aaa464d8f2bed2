# Tuned gains of the compared controllers, written by `make tune`
# (elhs_lab/tuning.py: Nelder-Mead in log space from the published gains,
# the same budget for every controller, tuning noise seed 2).
budget: 80
gains:
  asmc:
    controller.asmc.k1: 1.1136424356685157
    controller.asmc.k3: 69.21125365698468
    controller.asmc.ks: 69.02443373401597
    controller.asmc.lam: 7.8345440796351955
  bceso:
    controller.bceso.k1: 24.999999999999996
    controller.bceso.k2: 15.0
    controller.bceso.k3: 10.000000000000002
    observer.l1: 40.0
  gismc_ppc:
    controller.gismc_ppc.kappa0: 9.996498428250765
    controller.gismc_ppc.kappa1: 0.6823611889929513
    controller.gismc_ppc.kappa2: 79.10417202959043
    controller.gismc_ppc.observer_bandwidth_rad_s: 497.4138617145114
  pid:
    controller.pid.kd: 0.08765039655247459
    controller.pid.ki: 6.84951712500408
    controller.pid.kp: 761.5764242690601
  pidff:
    controller.pidff.kd: 0.11963984755240671
    controller.pidff.ki: 14.231062500099553
    controller.pidff.kp: 738.3458553812154
    controller.pidff.kv: 3.0755663662954813
method: nelder-mead-log
report:
  asmc:
    cost_mm: 960.0018368325974
    evaluations: 80
    start:
      controller.asmc.k1: 5.0
      controller.asmc.k3: 10.0
      controller.asmc.ks: 45.0
      controller.asmc.lam: 10.0
    start_cost_mm: 1983.8895833333336
  bceso:
    cost_mm: 1998.7625
    evaluations: 66
    start:
      controller.bceso.k1: 25.0
      controller.bceso.k2: 15.0
      controller.bceso.k3: 10.0
      observer.l1: 40.0
    start_cost_mm: 1998.7625
  gismc_ppc:
    cost_mm: 0.01777878041342957
    evaluations: 80
    start:
      controller.gismc_ppc.kappa0: 10.0
      controller.gismc_ppc.kappa1: 5.0
      controller.gismc_ppc.kappa2: 60.0
      controller.gismc_ppc.observer_bandwidth_rad_s: 120.0
    start_cost_mm: 0.021340432076882458
  pid:
    cost_mm: 0.21090184609895157
    evaluations: 80
    start:
      controller.pid.kd: 0.1
      controller.pid.ki: 10.0
      controller.pid.kp: 50.0
    start_cost_mm: 2.6845203797960244
  pidff:
    cost_mm: 0.08859785611330923
    evaluations: 80
    start:
      controller.pidff.kd: 0.1
      controller.pidff.ki: 10.0
      controller.pidff.kp: 50.0
      controller.pidff.kv: 60.0
    start_cost_mm: 1918.8187500000001
