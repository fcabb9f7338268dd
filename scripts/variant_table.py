#!/usr/bin/env python3
"""Variants of one agent on the same episodes, paired against the first: success, SPL, false
stops, timeouts, the tv goals, and McNemar's exact p against the first.

    scripts/variant_table.py NAME=EPISODES.jsonl NAME=EPISODES.jsonl ...
"""
import json, sys
from math import comb
def load(p):
    d={}
    for l in open(p):
        e=json.loads(l); d[e['episode']]=e
    return d
def p(b,c):
    n=b+c; k=min(b,c); return 1.0 if n==0 else min(1,2*sum(comb(n,i) for i in range(k+1))/2**n)
runs={a.split('=')[0]:load(a.split('=')[1]) for a in sys.argv[1:]}
base=list(runs)[0]
common=set.intersection(*[set(r) for r in runs.values()])
print("| variant | episodes | success | SPL | false stops | timeouts | tv success | tv false stops | vs", base, "(only base, only variant, p) |")
print("|---|---|---|---|---|---|---|---|---|")
for name,r in runs.items():
    ks=sorted(common); n=len(ks)
    tv=[k for k in ks if r[k]['goal']=='tv']
    s=sum(r[k]['success'] for k in ks)/n; spl=sum(r[k]['spl'] for k in ks)/n
    fs=sum(r[k]['false_stop'] for k in ks); to=sum(r[k]['timeout'] for k in ks)
    b=sum(runs[base][k]['success'] and not r[k]['success'] for k in ks); c=sum(r[k]['success'] and not runs[base][k]['success'] for k in ks)
    print(f"| {name} | {n} | {s:.3f} | {spl:.3f} | {fs} | {to} | {sum(r[k]['success'] for k in tv)}/{len(tv)} | {sum(r[k]['false_stop'] for k in tv)} | {b}, {c}, {p(b,c):.2f} |")
