#!/bin/sh
# PID 1 of the vcan guest (busybox): load the CAN and 9p modules, mount the host's root
# (read-only) and the build dir (read-write), create vcan0/vcan1 with the host's iproute2, run
# the command chrooted in the host root, hand its exit status back through the ctl share.
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
for m in $(cat /lib/modules/load.order); do
  insmod /lib/modules/$m || echo "guest: insmod $m failed"
done
mount -t 9p -o trans=virtio,version=9p2000.L ctl /mnt/ctl || echo "guest: no ctl share"
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=512000,cache=loose hostroot /mnt/root ||
  echo "guest: no host root share"
R=/mnt/root
B=$(cat /mnt/ctl/build)
mkdir -p /mnt/hosttmp
mount --bind $R/tmp /mnt/hosttmp
mount --rbind /proc $R/proc
mount --rbind /sys $R/sys
mount --rbind /dev $R/dev
mount -t tmpfs tmp $R/tmp
mount -t tmpfs run $R/run
mkdir -p $R/tmp/ctl
mount --bind /mnt/ctl $R/tmp/ctl
# A checkout under the host's /tmp (CI clones anywhere) stays visible under the guest's
# writable /tmp: bind its top folder back from the host's (read-only) view.
case "$B" in
  /tmp/*)
    top=${B#/tmp/}
    top=${top%%/*}
    mkdir -p "$R/tmp/$top"
    mount --bind "/mnt/hosttmp/$top" "$R/tmp/$top" || echo "guest: cannot expose /tmp/$top"
    ;;
esac
# The build folder last, read-write, over whatever the lines above exposed.
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 build "$R$B" || echo "guest: no build share"
chroot $R /bin/sh -c 'ip link set lo up; ip link add dev vcan0 type vcan && ip link set up vcan0 &&
  ip link add dev vcan1 type vcan && ip link set vcan1 mtu 16 && ip link set up vcan1' ||
  echo "guest: creating vcan0/vcan1 failed"
echo "guest: up after $(cut -d' ' -f1 /proc/uptime) s"
chroot $R /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin HOME=/root \
  /bin/sh /tmp/ctl/cmd
RC=$?
echo "guest: exit $RC after $(cut -d' ' -f1 /proc/uptime) s"
echo $RC > /mnt/ctl/rc
sync
poweroff -f
