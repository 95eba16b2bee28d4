#!/usr/bin/python3
# The plans of sslrl-grsim --csv files (docs/RESULTS.md, "Where plans break"): a decision of
# value in (0, 0.1] before any kick is a plan; kept when the next decision's value is at least
# 0.005 lower; split by the ball within 0.125 m of the robot's centre or not.
#   python3 plans.py run.csv [...]
import csv,sys,math
for fn in sys.argv[1:]:
    rows=[r for r in csv.DictReader(open(fn)) if r.get('mky') not in (None,'')]
    by={}
    for r in rows: by.setdefault(r['seed'],[]).append(r)
    stat={True:[0,0],False:[0,0]}
    for s,rs in by.items():
        dec=[r for r in rs if r['action']!='-1']
        for a,b in zip(dec,dec[1:]):
            try: v=float(a['value']); w=float(b['value'])
            except: continue
            if not (0 < v <= 0.1) or a['kicked']=='1': continue
            near=math.hypot(float(a['bx'])-float(a['rx']),float(a['by'])-float(a['ry']))<0.125
            kept = w <= v-0.005
            stat[near][0]+=1; stat[near][1]+=kept
    print(fn, 'ball at the robot: %d plans, %.0f%% kept; ball away: %d plans, %.0f%% kept'%(stat[True][0],100*stat[True][1]/max(1,stat[True][0]),stat[False][0],100*stat[False][1]/max(1,stat[False][0])))
