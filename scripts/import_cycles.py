#!/usr/bin/env python3
# Import circles between modules of both crates, crates/giraf-core/src/ and src/ (not the CLI,
# not tests, not comments). The root crate re-exports core's modules by name, so `crate::model`
# in src/ and `crate::model` in core are one module here:
#   python3 scripts/import_cycles.py 1   # between top-level folders
#   python3 scripts/import_cycles.py 2   # between files / submodules
import re,os,sys,collections,itertools
roots=['crates/giraf-core/src','src']
edges=collections.defaultdict(set)  # module path -> module paths used
def modname(path, root):
    p=path[len(root)+1:-3]
    parts=p.split('/')
    if parts[-1] in ('mod','lib'): parts=parts[:-1]
    return '::'.join(parts) or 'crate'
def drop_test_code(s):
    """Removes every `#[cfg(test)]` item: a `mod … { … }` through its closing brace, any other
    item through the end of its braces or its `;`. (Cutting at the first `#[cfg(test)]` left the
    rest of a file unread when a test-only helper came before the code.)"""
    out=[];i=0
    while True:
        j=s.find('#[cfg(test)]',i)
        if j<0: out.append(s[i:]); break
        out.append(s[i:j])
        k=j+len('#[cfg(test)]')
        # the item ends at the `;` before any `{`, or at the brace that closes its first `{`
        depth=0;end=len(s)
        for n in range(k,len(s)):
            ch=s[n]
            if ch==';' and depth==0: end=n+1; break
            if ch=='{': depth+=1
            elif ch=='}':
                depth-=1
                if depth==0: end=n+1; break
        i=end
    return ''.join(out)
for root,dp,fn in ((r,dp,fn) for r in roots for dp,dn,fn in os.walk(r)):
    if 'bin' in dp.split('/'): continue
    for f in fn:
        # tests.rs files are `#[cfg(test)] mod tests;` modules: test code, like the cut below.
        if not f.endswith('.rs') or f == 'tests.rs': continue
        path=os.path.join(dp,f); m=modname(path, root)
        s="\n".join(l for l in open(path).read().split("\n") if not l.strip().startswith("//"))
        s=drop_test_code(s)
        for u in re.findall(r'(?:crate|giraf_core|giraf)::([a-z_]+(?:::[a-z_]+)?)', s):
            edges[m].add(u)
level=int(sys.argv[1]) if len(sys.argv)>1 else 1
def top(x,n): return '::'.join(x.split('::')[:n])
g=collections.defaultdict(set)
for a,bs in edges.items():
    for b in bs:
        ta,tb=top(a,level),top(b,level)
        if ta!=tb: g[ta].add(tb)
# find cycles of length 2 and SCCs
idx={};low={};st=[];on=set();sccs=[];c=[0]
def sc(v):
    idx[v]=low[v]=c[0];c[0]+=1;st.append(v);on.add(v)
    for w in g.get(v,()):
        if w not in idx: sc(w);low[v]=min(low[v],low[w])
        elif w in on: low[v]=min(low[v],idx[w])
    if low[v]==idx[v]:
        comp=[]
        while True:
            w=st.pop();on.discard(w);comp.append(w)
            if w==v: break
        if len(comp)>1: sccs.append(sorted(comp))
sys.setrecursionlimit(10000)
for v in list(g): 
    if v not in idx: sc(v)
print('cycles (strongly connected groups) at depth',level,':',sccs if sccs else 'none')
for comp in sccs:
    for a in comp:
        print('  ',a,'->',sorted(x for x in g[a] if x in comp))
# Non-zero when imports go in a circle, so the test command can hold the layering.
sys.exit(1 if sccs else 0)
