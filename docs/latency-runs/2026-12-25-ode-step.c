#include <ode/ode.h>
#include <stdio.h>
#include <time.h>
static double now(void){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+1e-9*t.tv_nsec;}
int main(void){
  dInitODE2(0);
  dWorldID w=dWorldCreate(); dWorldSetGravity(w,0,0,0); dWorldSetAutoDisableFlag(w,0);
  dThreadingImplementationID th=dThreadingAllocateSelfThreadedImplementation();
  dWorldSetStepThreadingImplementation(w,dThreadingImplementationGetFunctions(th),th);
  dJointGroupID cg=dJointGroupCreate(0);
  dBodyID ball=dBodyCreate(w); dMass m; dMassSetSphereTotal(&m,0.043,0.0215); dBodySetMass(ball,&m);
  dBodyID rob=dBodyCreate(w); dBodySetKinematic(rob);
  for(int mode=0;mode<3;mode++){
    if(mode==2) dWorldSetQuickStepNumIterations(w,4);
    int N=200000; double t0=now();
    for(int i=0;i<N;i++){
      dBodySetPosition(ball,0.1,0,0.0215); dBodySetLinearVel(ball,0.5,0,0);
      dBodySetPosition(rob,0,0,0.07); dBodySetLinearVel(rob,1,0,0);
      dContact c={0}; c.surface.mode=dContactBounce|dContactApprox1; c.surface.mu=0.8; c.surface.bounce=0.16;
      c.geom.pos[0]=0.08;c.geom.pos[2]=0.0215;c.geom.normal[0]=-1;c.geom.depth=0.001;
      dJointID j=dJointCreateContact(w,cg,&c); dJointAttach(j,ball,rob);
      if(mode==0) dWorldStep(w,0.001); else dWorldQuickStep(w,0.001);
      dJointGroupEmpty(cg);
    }
    printf("%s: %.2f us/step\n", mode==0?"dWorldStep":mode==1?"QuickStep(20)":"QuickStep(4)", (now()-t0)/N*1e6);
  }
  return 0;
}
