# Writes legacy_hermite_versions.exnode/.exelem (run in tests/data); the .zinc.exf is what
# cmlibs.zinc 4.2.1 writes after reading them (Region.readFile twice, then writeFile).
import math, sys
# two tricubic Hermite elements, node 2/5/8/11 (shared) carry 2 versions in the legacy layout
labels = ["d/ds1","d/ds2","d2/ds1ds2","d/ds3","d2/ds1ds3","d2/ds2ds3","d3/ds1ds2ds3"]
def xyz(X,Y,Z):
    return [X + 0.1*math.sin(Y), Y + 0.05*X*Z, Z + 0.02*X*X]
nodes = {}
nid = 0
grid = {}
for k in range(2):
  for j in range(2):
    for i in range(3):
      nid += 1; grid[(i,j,k)] = nid
def params(X,Y,Z, v):
    h=1e-6
    f=xyz(X,Y,Z)
    dx=[(a-b)/(2*h) for a,b in zip(xyz(X+h,Y,Z),xyz(X-h,Y,Z))]
    dy=[(a-b)/(2*h) for a,b in zip(xyz(X,Y+h,Z),xyz(X,Y-h,Z))]
    dz=[(a-b)/(2*h) for a,b in zip(xyz(X,Y,Z+h),xyz(X,Y,Z-h))]
    s = 1.0 if v == 0 else 0.5   # version 2 holds halved d/ds1 (scaled back by 2 in element 2)
    out=[]
    for c in range(3):
        out.append([f[c], dx[c]*s, dy[c], 0.0, dz[c], 0.0, 0.0, 0.0])
    return out
o = open("lh.exnode","w")
o.write(" Group name: block\n")
o.write(" #Fields=1\n 1) coordinates, coordinate, rectangular cartesian, #Components=3\n")
for c,n in zip("xyz",(1,9,17)):
    o.write("   %s.  Value index=%d, #Derivatives=7 (%s), #Versions=1\n" % (c,n,",".join(labels)))
def writenode(i,j,k,vers):
    o.write(" Node: %d\n" % grid[(i,j,k)])
    ps=[params(i,j,k,v) for v in range(vers)]
    for c in range(3):
        vals=[]
        for v in range(vers): vals += ps[v][c]
        o.write(" " + " ".join("%.17g"%x for x in vals) + "\n")
for key in sorted(grid, key=lambda t: grid[t]):
    if key[0] != 1: writenode(*key, 1)
o.write(" #Fields=1\n 1) coordinates, coordinate, rectangular cartesian, #Components=3\n")
for c,n in zip("xyz",(1,17,33)):
    o.write("   %s.  Value index=%d, #Derivatives=7 (%s), #Versions=2\n" % (c,n,",".join(labels)))
for key in sorted(grid, key=lambda t: grid[t]):
    if key[0] == 1: writenode(*key, 2)
o.close()
e = open("lh.exelem","w")
e.write(" Group name: block\n Shape.  Dimension=3\n #Scale factor sets= 1\n   c.Hermite*c.Hermite*c.Hermite, #Scale factors=64\n #Nodes= 8\n #Fields=1\n")
e.write(" 1) coordinates, coordinate, rectangular cartesian, #Components=3\n")
def comp(c, el):
    e.write("   %s.  c.Hermite*c.Hermite*c.Hermite, no modify, standard node based.\n     #Nodes= 8\n" % c)
    for n in range(8):
        i = n & 1
        shared = (el == 1 and i == 1) or (el == 2 and i == 0)
        base = 8 if (shared and el == 2) else 0
        e.write("      %d.  #Values=8\n       Value indices: %s\n       Scale factor indices: %s\n" % (
            n+1, " ".join(str(base+k+1) for k in range(8)), " ".join(str(8*n+k+1) for k in range(8))))
for el in (1,2):
    if el == 2:
        e.write(" #Scale factor sets= 1\n   c.Hermite*c.Hermite*c.Hermite, #Scale factors=64\n #Nodes= 8\n #Fields=1\n")
        e.write(" 1) coordinates, coordinate, rectangular cartesian, #Components=3\n")
    for c in "xyz": comp(c, el)
    i0 = el-1
    ns = [grid[(i0+(n&1),(n>>1)&1,(n>>2)&1)] for n in range(8)]
    e.write(" Element: %d 0 0\n   Nodes:\n     %s\n   Scale factors:\n" % (el, " ".join(map(str,ns))))
    sf=[]
    for n in range(8):
        i=n&1
        shared = (el == 2 and i == 0)
        for k in range(8):
            sf.append(2.0 if (shared and k == 1) else 1.0)
    for r in range(0,64,8): e.write("     " + " ".join("%g"%x for x in sf[r:r+8]) + "\n")
e.close()
