# Instructions per call of servo_apply from a callgrind output file (see README.md here).
import sys,re
names={}; calls=0; cur=None; incl=0; pending=False
for line in open(sys.argv[1]):
    m=re.match(r'cfn=\((\d+)\)(?: (.*))?',line)
    if m:
        if m.group(2): names[m.group(1)]=m.group(2)
        cur=names.get(m.group(1),''); continue
    m=re.match(r'calls=(\d+)',line)
    if m and cur and 'servo_apply' in cur:
        calls+=int(m.group(1)); pending=True; continue
    if pending:
        incl+=int(line.split()[1]); pending=False
print(f"calls {calls} inclusive Ir {incl} Ir/call {incl/calls:.0f}")
